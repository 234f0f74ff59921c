#!/usr/bin/env python
"""Train an SB3 agent on a hyperloop_env task and benchmark it: ``python train.py --help``.

The work is done in :mod:`agents.train` (one run) and :mod:`agents.sweep` (a sweep over
algorithms and seeds on Ray or a local process pool, when the command line holds a sweep
flag such as ``--seeds 0-9``, ``--backend ray`` or ``--algo sac,ppo``); this file only
hands it the command line.
"""

import sys

from agents.sweep import dispatch

if __name__ == "__main__":
    sys.exit(dispatch(sys.argv[1:]))
