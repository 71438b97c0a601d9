"""Files shipped inside the package: the default policy and the training presets.

In the source tree ``default`` and ``configs`` are symbolic links to ``trained/default`` (itself
a link to the shipped policy's folder; ``trained/MANIFEST.md`` says which) and ``configs``, so
there is one copy of each file; ``pip install .`` (a wheel) copies whatever they point to at
build time (``[tool.setuptools.package-data]`` in pyproject.toml). Reach them through
:func:`default_policy` and :func:`preset`, which use :mod:`importlib.resources`.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

#: the default policy's folder inside the package
POLICY_DIR = "default"


def _path(*parts: str) -> Path:
    p = resources.files(__name__).joinpath(*parts)
    path = Path(str(p))
    return path.resolve() if path.exists() else path


def default_policy(kind: str = "checkpoint.pt") -> Path:
    """The shipped default policy: ``checkpoint.pt`` or ``policy.onnx``."""
    return _path(POLICY_DIR, kind)


def presets() -> tuple[str, ...]:
    """Names of the packaged training presets (``configs/*.yaml``)."""
    d = resources.files(__name__).joinpath("configs")
    if not d.is_dir():
        return ()
    return tuple(sorted(f.name[:-5] for f in d.iterdir() if f.name.endswith(".yaml")))


def preset(name: str) -> Path:
    """The packaged preset ``name`` (``a1_vi_lat20``; ``.yaml`` may be given)."""
    name = name.removesuffix(".yaml")
    if name not in presets():
        raise ValueError(f"unknown preset {name!r}; available: {', '.join(presets())}")
    return _path("configs", name + ".yaml")


def resolve_config(arg: str | None) -> Path:
    """A ``--config`` argument: an existing YAML file, else a preset name; None is the default
    preset ``a1_vi_lat20``."""
    if arg is None:
        return preset("a1_vi_lat20")
    path = Path(arg)
    if path.is_file():
        return path
    if "/" not in arg and arg.removesuffix(".yaml") in presets():
        return preset(arg)
    raise ValueError(
        f"config {arg!r}: no such file (or preset: {', '.join(presets()) or 'none packaged'})"
    )


__all__ = ["POLICY_DIR", "default_policy", "preset", "presets", "resolve_config"]
