"""hiercontrol: hierarchical legged-robot control (policy -> per-joint law at 1 kHz)."""

from importlib import metadata as _metadata

try:
    __version__ = _metadata.version("hiercontrol")
except _metadata.PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0"
