"""``python -m hyperloop_env.benchmark``: :func:`hyperloop_env.benchmark.cli.main`."""

import sys

from hyperloop_env.benchmark.cli import main

sys.exit(main())
