"""``python -m hiercontrol.cli``."""

import sys

from hiercontrol.cli import main

if __name__ == "__main__":
    sys.exit(main())
