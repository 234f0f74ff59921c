"""Entry point: ``python -m baselines.hardware_study``."""

import sys

from .cli import main

sys.exit(main())
