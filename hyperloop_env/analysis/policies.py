"""The controllers and models the analysis drives, found through :mod:`hyperloop_env.plugins` as the benchmark does.

A registered controller is built on a probe env of the kind it needs (its registered observation
mode and env overrides over the given env arguments); a saved model through the registered model
loader. Either way the policy comes back with the env arguments it must run on.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import gymnasium as gym

from hyperloop_env import plugins

__all__ = ["AnalysedPolicy", "controller_policy", "model_policy", "policy_object", "linear_realisation"]


@dataclasses.dataclass(eq=False)
class AnalysedPolicy:
    """A policy to analyse: its row name, the policy, and the env arguments it runs on."""

    name: str
    policy: object
    env_kwargs: dict
    source: str  # "controller NAME" or "model PATH"


def controller_policy(name: str, env_id: str, env_kwargs: dict, row_name: str | None = None,
                      **options) -> AnalysedPolicy:
    """The registered controller ``name`` built for ``env_id`` with ``env_kwargs`` (ValueError if unknown);
    ``options`` go to its factory (e.g. ``tuned=False`` for the baselines' untuned lqg)."""
    entry = plugins.controller_entry(name)
    kw = entry.env_kwargs_for(env_kwargs)
    env = gym.make(env_id, **kw)
    try:
        ctrl = entry.factory(env, **options)
    finally:
        env.close()
    return AnalysedPolicy(row_name or name, ctrl, kw, f"controller {name}")


def model_policy(path, env_id: str, env_kwargs: dict, row_name: str | None = None, **options) -> AnalysedPolicy:
    """A saved model (``agents.load_policy`` through the plugins) for ``env_id``; FileNotFoundError if absent."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"model file not found: {p}")
    pol = plugins.load_model(p, env_id=env_id, env_kwargs=dict(env_kwargs), **options)
    # a run directory's model.zip is named after its directory
    name = row_name or (p.parent.name if p.stem == "model" else p.stem)
    return dataclasses.replace(policy_object(pol, env_kwargs, name), source=f"model {p}")


def policy_object(policy, env_kwargs: dict, name: str) -> AnalysedPolicy:
    """An already built policy: its ``observe`` and ``env_overrides`` (where it has them) over ``env_kwargs``,
    as the shared evaluator reads them."""
    kw = dict(env_kwargs)
    if getattr(policy, "observe", None) is not None:
        kw["observe"] = policy.observe
    kw.update(dict(getattr(policy, "env_overrides", None) or {}))
    return AnalysedPolicy(name, policy, kw, f"policy {type(policy).__name__}")


def linear_realisation(policy):
    """The policy's exact linear realisation (its ``discrete_realisation()``), or None where it has none."""
    fn = getattr(policy, "discrete_realisation", None)
    if not callable(fn):
        return None
    try:
        real = fn()
    except (ValueError, NotImplementedError):
        return None
    # baselines.base.DiscreteRealisation: one corner's LTI filter and where each corner's block lies
    return real if callable(getattr(real, "linear_system", None)) and hasattr(real, "block_indices") else None
