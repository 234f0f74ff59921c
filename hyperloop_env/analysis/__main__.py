"""``python -m hyperloop_env.analysis``: :func:`hyperloop_env.analysis.cli.main`."""

import sys

from hyperloop_env.analysis.cli import main

sys.exit(main())
