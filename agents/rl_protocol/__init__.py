"""The RL protocol: SAC, PPO and TD3 learning the whole controller, many training runs each, scored as RL papers do.

:mod:`~agents.rl_protocol.methods` names the methods (algorithm x observation mode, and the
shipped residual), :mod:`~agents.rl_protocol.curves` turns the runs' in-training evaluations
into sample-efficiency curves, :mod:`~agents.rl_protocol.cli` is ``python -m agents.rl_protocol``.
"""

from .methods import CURVE_CONDITIONS, METHODS, Method

__all__ = ["CURVE_CONDITIONS", "METHODS", "Method"]
