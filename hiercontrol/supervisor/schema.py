"""The supervisor config's schema version, its one cross-field rule, and a check of a plain
config (``dict``, as a bundle's ``deploy.yaml`` holds it) against the JSON schema that
:class:`~hiercontrol.supervisor.config.SupervisorConfig` writes (``model_json_schema()``).

numpy and the standard library only, with relative imports: ``hiercontrol export --bundle``
copies this module with the detectors and the safe mode into the bundle, where pydantic is not
installed. The ranges are pydantic's (the schema is generated from the model, never written
by hand); :func:`check` reads them as pydantic does: a missing key takes its default, an
unknown one is an error, a number must be a number.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

#: the version of :class:`~hiercontrol.supervisor.config.SupervisorConfig`'s fields and their
#: meaning; a bundle refuses a config written for another
SCHEMA_VERSION = 3


def ramp_fits(ramp_s: float, crouch_s: float) -> str | None:
    """Why a safe mode's stiffness ramp cannot run (it ramps up during the crouch), or None."""
    if ramp_s > crouch_s:
        return (f"ramp_s must be <= crouch_s={crouch_s} (the stiffness ramps up during the "
                f"crouch), got {ramp_s}")  # fmt: skip
    return None


#: JSON schema's bounds (pydantic's ``gt``, ``ge``, ``lt``, ``le``): key, text, test
_BOUNDS = (
    ("exclusiveMinimum", ">", lambda v, b: v > b),
    ("minimum", ">=", lambda v, b: v >= b),
    ("exclusiveMaximum", "<", lambda v, b: v < b),
    ("maximum", "<=", lambda v, b: v <= b),
)


def _range(spec: dict) -> str:
    parts = [f"{op} {spec[k]:g}" for k, op, _ in _BOUNDS if k in spec]
    return " and ".join(parts) if parts else "any finite number"


def _number(value: Any, spec: dict, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where}: must be a number ({_range(spec)}), got {value!r}")
    v = float(value)
    if not math.isfinite(v) or not all(ok(v, spec[k]) for k, _, ok in _BOUNDS if k in spec):
        raise ValueError(f"{where}: must be {_range(spec)}, got {value!r}")
    return v


def _value(value: Any, spec: dict, root: dict, where: str) -> Any:
    if "$ref" in spec:
        spec = root["$defs"][spec["$ref"].rsplit("/", 1)[-1]]
    kind = spec.get("type")
    if kind == "object":
        return _object(value, spec, root, where)
    if kind == "array":
        items = spec.get("prefixItems", [])
        if not isinstance(value, list | tuple) or len(value) != len(items):
            raise ValueError(f"{where}: must be a list of {len(items)} numbers, got {value!r}")
        return tuple(_value(v, s, root, f"{where}.{i}") for i, (v, s) in
                     enumerate(zip(value, items, strict=True)))  # fmt: skip
    if kind == "number":
        return _number(value, spec, where)
    raise ValueError(f"{where}: the schema's type {kind!r} is not one this check reads")


def _object(value: Any, spec: dict, root: dict, where: str) -> SimpleNamespace:
    if not isinstance(value, dict):
        raise ValueError(f"{where}: must be a mapping, got {value!r}")
    props = spec.get("properties", {})
    unknown = sorted(set(value) - set(props))
    if unknown:
        raise ValueError(f"{where}.{unknown[0]}: unknown key (expected one of "
                         f"{', '.join(props)})")  # fmt: skip
    out = {}
    for name, sub in props.items():
        if name in value:
            out[name] = _value(value[name], sub, root, f"{where}.{name}")
        elif "default" in sub:
            out[name] = _value(sub["default"], sub, root, f"{where}.{name}")
        else:  # a nested model's default: every field at its default
            out[name] = _value({}, sub, root, f"{where}.{name}")
    return SimpleNamespace(**out)


def check(config: dict, schema: dict, where: str = "supervisor.config") -> SimpleNamespace:
    """``config`` checked against ``schema`` (``SupervisorConfig.model_json_schema()``), as an
    object with the model's attributes (``.safe_mode.kd``); a ``ValueError`` in one line names
    the first bad field (``where.field``) and its range."""
    out = _object(config, schema, schema, where)
    safe = out.safe_mode
    why = ramp_fits(safe.ramp_s, safe.crouch_s)
    if why is not None:
        raise ValueError(f"{where}.safe_mode: {why}")
    return out


__all__ = ["SCHEMA_VERSION", "check", "ramp_fits"]
