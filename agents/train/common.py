"""What the :mod:`agents.train` modules share: the defaults, :class:`CLIError` and :func:`warn`."""

from __future__ import annotations

import sys


DEFAULT_ENV = "hyperloop_env/HyperloopPod-v1"
#: the algorithm of a plain ``python train.py`` (agents/hyperparams/ppo.yml: the residual on LQG over the suite's
#: conditions; PPO steps 64 pods of the native vector env, some 60x SAC's env steps per second here)
DEFAULT_ALGO = "ppo"
BASELINES = ("passive", "lead", "lead_pd", "skyhook", "lqr", "lqg", "preview_lqr", "mpc")
CHECKPOINT_PREFIX = "rl_model"
EXIT_INTERRUPTED = 130


class CLIError(Exception):
    """A user error: printed argparse-style, exit status ``code``."""

    def __init__(self, message: str, code: int = 2):
        super().__init__(message)
        self.code = code


def warn(msg: str):
    """Print ``warning: msg`` to stderr (a user-facing warning of the command, not a Python warning)."""
    print(f"warning: {msg}", file=sys.stderr, flush=True)
