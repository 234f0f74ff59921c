"""``python -m agents.rl_protocol``: see :mod:`agents.rl_protocol.cli`."""

import sys

from .cli import main

sys.exit(main())
