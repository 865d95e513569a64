"""``python -m hydrogrip``: the command line (guarded, so spawned worker processes do not re-run it)."""

import sys

from hydrogrip.cli import main

__all__ = []

if __name__ == "__main__":
    sys.exit(main())
