"""``python -m hiercontrol.cli``."""

import sys

from hiercontrol.cli import main

sys.exit(main())
