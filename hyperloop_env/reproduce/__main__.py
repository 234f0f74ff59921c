"""``python -m hyperloop_env.reproduce --out DIR``: see :mod:`hyperloop_env.reproduce`."""

import sys

from hyperloop_env.reproduce.cli import main

if __name__ == "__main__":
    sys.exit(main())
