"""Gymnasium environments of the pod and the quarter suspension."""

from hyperloop_env.envs.config import EnvConfig, PodConfig, QuarterConfig
from hyperloop_env.envs.pod import PodEnv, QuarterSuspensionEnv
from hyperloop_env.envs.vector import PodVectorEnv, QuarterSuspensionVectorEnv

__all__ = ["PodEnv", "QuarterSuspensionEnv", "PodVectorEnv", "QuarterSuspensionVectorEnv",
           "EnvConfig", "PodConfig", "QuarterConfig"]
