"""The Stable-Baselines3 algorithms the agents train: their names (:data:`ALGOS`) and classes (:func:`algo_class`)."""

from __future__ import annotations

__all__ = ["ALGOS", "algo_class"]

ALGOS = ("sac", "ppo", "td3")


def algo_class(algo: str):
    """The Stable-Baselines3 class of ``algo`` ("sac", "ppo" or "td3")."""
    from stable_baselines3 import PPO, SAC, TD3

    classes = {"sac": SAC, "ppo": PPO, "td3": TD3}
    if algo not in classes:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {', '.join(ALGOS)}")
    return classes[algo]
