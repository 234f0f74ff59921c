"""``python -m baselines.tuning``: :func:`baselines.tuning.main`."""

import sys

from . import main

if __name__ == "__main__":
    sys.exit(main())
