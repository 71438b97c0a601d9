"""hiercontrol: hierarchical legged-robot control (policy -> per-joint law at 1 kHz)."""

from importlib import metadata as _metadata

try:
    __version__ = _metadata.version("hiercontrol")
except _metadata.PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0"

#: the public API (:mod:`hiercontrol.api`), loaded on first use so ``import hiercontrol`` stays
#: cheap for the CLI
_API = ("evaluate", "export", "load_policy", "run", "train")


def __getattr__(name: str):
    if name in _API:
        from hiercontrol import api

        return getattr(api, name)
    raise AttributeError(f"module 'hiercontrol' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])
