"""Moved to :mod:`hiercontrol.terrains.periodic`; this name stays for old imports."""

from hiercontrol.terrains.periodic import *  # noqa: F403
from hiercontrol.terrains.periodic import _EPS, _MIN_FIT, obstacle_starts  # noqa: F401
