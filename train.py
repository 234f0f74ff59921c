#!/usr/bin/env python
"""Train an SB3 agent on a hyperloop_env task and benchmark it: ``python train.py --help``.

The work is done in :mod:`agents.train`; this file only hands it the command line.
"""

import sys

from agents.train import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
