"""Dotted ``key=value`` overrides of a pydantic config, and one-line validation errors.

``hiercontrol train ppo.learning_rate=3e-4 env.reward.lin.weight=2`` changes those fields of the
preset before it is validated, exactly as if the YAML had said so. Values are YAML scalars or
flow collections (``3e-4``, ``true``, ``null``, ``[256, 128]``, ``{weight: 0}``); an unknown key
is an error that names it and the nearest valid keys. Integer parts index lists
(``segments.0.height=0.1``). Pure functions, no I/O.
"""

from __future__ import annotations

import copy
import difflib
import re
import types
import typing
from collections.abc import Iterable, Sequence
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

M = TypeVar("M", bound=BaseModel)


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2 floats: ``3e-4`` is a number, not a string."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\d+\.?\d*|\.\d+)[eE][-+]?\d+$"),
    list("-+0123456789."),
)


def parse_value(text: str) -> Any:
    """A YAML scalar or flow collection; text YAML cannot read stays a string."""
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError:
        return text


def parse_overrides(items: Iterable[str]) -> list[tuple[str, Any]]:
    """``["a.b=1", ...]`` -> ``[("a.b", 1), ...]``; an item without ``=`` is an error."""
    out = []
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key or key.startswith(".") or key.endswith(".") or ".." in key:
            raise ValueError(f"override {item!r} is not KEY=VALUE (e.g. ppo.learning_rate=3e-4)")
        out.append((key, parse_value(value)))
    return out


def _unwrap(annotation: Any) -> tuple[str, Any]:
    """What a field holds: ("model", cls), ("seq", item annotation), ("map", value annotation)
    or ("leaf", None)."""
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        for arg in typing.get_args(annotation):
            kind = _unwrap(arg)
            if kind[0] != "leaf":
                return kind
        return ("leaf", None)
    if origin is typing.Annotated:
        return _unwrap(typing.get_args(annotation)[0])
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return ("model", annotation)
    if origin in (tuple, list):
        args = [a for a in typing.get_args(annotation) if a is not Ellipsis]
        return ("seq", args[0] if args else Any)
    if origin is dict:
        kv = typing.get_args(annotation)
        return ("map", kv[1] if len(kv) == 2 else Any)
    return ("leaf", None)


def valid_keys(model: type[BaseModel], prefix: str = "") -> list[str]:
    """Every dotted key of ``model`` (nested models included, lists and maps as one key)."""
    keys = []
    for name, field in model.model_fields.items():
        key = prefix + name
        keys.append(key)
        kind, sub = _unwrap(field.annotation)
        if kind == "model":
            keys += valid_keys(sub, key + ".")
    return keys


def _unknown(full: str, part: str, siblings: Sequence[str], root: type[BaseModel], prefix: str):
    parent = full[: -len(part)]
    near = [parent + k for k in difflib.get_close_matches(part, siblings, n=3, cutoff=0.5)]
    near += [
        k
        for k in difflib.get_close_matches(full, valid_keys(root, prefix), n=3, cutoff=0.6)
        if k not in near
    ]
    if near:
        return ValueError(f"unknown key {full!r}; did you mean: {', '.join(near[:4])}")
    valid = ", ".join(parent + s for s in siblings[:12])
    return ValueError(f"unknown key {full!r}; valid keys here: {valid}")


def apply_overrides(
    data: dict,
    overrides: Iterable[tuple[str, Any]] | Iterable[str],
    model: type[BaseModel],
    prefix: str = "",
) -> dict:
    """A copy of ``data`` (``model``'s ``model_dump()``) with ``overrides`` set.

    Keys are checked against ``model``'s fields; ``prefix`` (e.g. ``"course."``) is how the
    keys are written on the command line and is shown in errors. Validation is the caller's
    (``model.model_validate``), so the YAML's own checks apply.
    """
    items: list[Any] = list(overrides)
    if items and isinstance(items[0], str):
        items = parse_overrides(items)
    data = copy.deepcopy(data)
    for key, value in items:
        if prefix and not key.startswith(prefix):
            raise ValueError(f"override {key!r} must start with {prefix!r}")
        parts = key[len(prefix) :].split(".")
        node: Any = data
        kind, sub = "model", model
        done = prefix
        for i, part in enumerate(parts):
            last = i == len(parts) - 1
            full = done + part
            if kind == "model":
                if part not in sub.model_fields:
                    raise _unknown(full, part, list(sub.model_fields), model, prefix)
                nxt = _unwrap(sub.model_fields[part].annotation)
            elif kind == "seq":
                if not part.lstrip("-").isdigit():
                    raise ValueError(f"{done[:-1]!r} is a list: {full!r} needs an integer index")
                idx = int(part)
                if not -len(node) <= idx < len(node):
                    raise ValueError(f"{full!r}: index out of range ({len(node)} items)")
                nxt = _unwrap(sub)
                part = idx
            elif kind == "map":
                nxt = _unwrap(sub)
            else:
                raise ValueError(f"{done[:-1]!r} is a value, not a section: cannot set {full!r}")
            if last:
                node[part] = value
                break
            child = node[part] if kind == "seq" or part in node else None
            if child is None:
                child = {} if nxt[0] in ("model", "map") else child
                if child is None:
                    raise ValueError(f"{full!r} is a value, not a section: cannot set {key!r}")
            elif isinstance(child, tuple):
                child = list(child)
            node[part] = child
            node, (kind, sub) = child, nxt
            done = full + "."
    return data


def override_model(obj: M, overrides: Iterable[str], prefix: str = "") -> M:
    """``obj`` with ``overrides`` (``KEY=VALUE`` strings) applied and validated again."""
    items = parse_overrides(overrides)
    if not items:
        return obj
    cls = type(obj)
    return cls.model_validate(apply_overrides(obj.model_dump(), items, cls, prefix))


def split_fields(text: str | None) -> list[str]:
    """``"a=1,b=[0, 1],c.d=2"`` -> ``["a=1", "b=[0, 1]", "c.d=2"]``: the commas outside
    brackets separate the items (a flag's ``FIELD=V[,...]``)."""
    items, depth, start = [], 0, 0
    text = text or ""
    for i, ch in enumerate(text):
        depth += (ch in "[{") - (ch in "]}")
        if ch == "," and depth == 0:
            items.append(text[start:i])
            start = i + 1
    items.append(text[start:])
    return [t.strip() for t in items if t.strip()]


def override_fields(obj: M, text: str | None, flag: str) -> M:
    """``obj`` with the ``FIELD=V[,...]`` of a command-line ``flag`` (dotted keys for nested
    models) applied and validated; any error is a ``ValueError`` in one line naming ``flag``,
    the field and its allowed range."""
    try:
        return override_model(obj, split_fields(text))
    except ValidationError as e:
        raise ValueError(f"{flag}: {format_validation_error(e)}") from None
    except ValueError as e:
        raise ValueError(f"{flag}: {e}") from None


def format_validation_error(err: ValidationError, prefix: str = "") -> str:
    """A pydantic error in one line per problem: ``key: reason (got value)``, no links."""
    lines = []
    for e in err.errors(include_url=False):
        loc = ".".join(str(p) for p in e.get("loc", ()))
        msg = e.get("msg", "invalid")
        msg = msg.removeprefix("Value error, ")
        got = e.get("input")
        shown = "" if isinstance(got, dict | list) else f" (got {got!r})"
        if e.get("type") == "extra_forbidden":
            msg, shown = "unknown key", ""
        lines.append(f"{prefix}{loc}: {msg}{shown}" if loc else f"{msg}{shown}")
    return "; ".join(lines) if lines else str(err)


__all__ = [
    "apply_overrides",
    "format_validation_error",
    "override_fields",
    "override_model",
    "parse_overrides",
    "parse_value",
    "split_fields",
    "valid_keys",
]
