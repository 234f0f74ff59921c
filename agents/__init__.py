"""Stable-Baselines3 agents for the hyperloop_env tasks.

* :mod:`agents.config`: hyperparameters in YAML keyed by env id (``agents/hyperparams/<algo>.yml``,
  as rl-baselines3-zoo), with unknown keys rejected.
* :mod:`agents.checks`: the check of every hyperparameter's value, and the ceilings of the sizes.
* :mod:`agents.literals`: zoo-style literal strings (``"dict(net_arch=[64, 64])"``) read as data, never evaluated.
* :mod:`agents.residual`: residual mode, the agent's action added to a classical controller's.
* :mod:`agents.policy`: a trained model as a controller on raw observations (its saved
  normalisation and frame stack applied), for the shared evaluator; :func:`load_policy`.
* :mod:`agents.train`: the ``train.py`` command (train, checkpoint, resume, benchmark).
"""

from .config import ALGOS, load_hyperparams
from .policy import ObsNormalizer, TrainedPolicy, load_policy
from .residual import ResidualPolicy, ResidualWrapper, VecResidualWrapper

__all__ = ["ALGOS", "load_hyperparams", "load_policy", "ObsNormalizer", "TrainedPolicy", "ResidualPolicy",
           "ResidualWrapper", "VecResidualWrapper", "main"]


def main(argv=None) -> int:
    """``train.py``'s entry point (see :mod:`agents.train`)."""
    from .train import main as _main

    return _main(argv)
