"""Parity of an exported controller with the Python one: both driven in lockstep over whole episodes.

:func:`parity` exports ``source`` (a model zip or a registered controller name) for one condition,
runs the Python policy and the graph (onnxruntime) side by side on the same observations of a
native vector env (one pod per seed; the Python policy's actions drive it), and returns the
largest action difference over every step of every episode. :func:`suite_parity` does that for
conditions of a benchmark suite (each exported for its own condition, as the benchmark loads the
zip per condition).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import gymnasium as gym
import numpy as np

from .build import export_controller, export_model
from .onnx_policy import OnnxPolicy

__all__ = ["ParityResult", "export_source", "is_model_path", "parity", "suite_parity", "PARITY_TOLERANCE"]

#: the largest action difference (action units, in [-1, 1]) accepted between the graph and the Python controller
PARITY_TOLERANCE = 1e-5


@dataclasses.dataclass(frozen=True)
class ParityResult:
    """The largest |action difference| of an exported controller against its source over whole episodes."""

    source: str
    condition: str
    scenario: str
    seeds: tuple
    steps: int
    """Control steps compared (all pods together)."""
    max_abs_diff: float
    n_state: int
    precision: str

    @property
    def ok(self) -> bool:
        return self.max_abs_diff <= PARITY_TOLERANCE


def is_model_path(source) -> bool:
    """True for a path to a model file (``.zip``), False for a controller name."""
    return str(source).lower().endswith(".zip") or Path(str(source)).is_file()


def export_source(source, env_id: str, env_kwargs: dict, options: dict | None = None, precision: str = "split"):
    """``(ModelProto, python policy)`` of a model zip or a registered controller name, for ``env_kwargs``."""
    if is_model_path(source):
        if options:
            raise ValueError("controller options are for a controller name, not a model file")
        return export_model(source, env_id, env_kwargs, precision=precision)
    return export_controller(str(source), env_id, env_kwargs, options, precision=precision)


def parity(source, env_id: str, env_kwargs: dict | None = None, scenario: str = "roughness", seeds=(3_000_000,),
           options: dict | None = None, precision: str = "split", condition: str = "", episode_steps=None,
           exported=None):
    """Export ``source`` for ``env_kwargs`` and compare it with the Python policy over whole episodes.

    ``episode_steps``: episodes of that many control steps instead of the env's own length.
    ``exported``: an ``(ModelProto, python policy)`` pair of :func:`export_source` to use instead.
    """
    env_kwargs = {k: v for k, v in dict(env_kwargs or {}).items() if k != "scenario"}
    proto, py = exported if exported is not None else export_source(source, env_id, env_kwargs, options, precision)
    onnx_policy = OnnxPolicy(proto.SerializeToString())
    kw = dict(env_kwargs, scenario=scenario, observe=onnx_policy.observe, **onnx_policy.env_overrides)
    if episode_steps is not None:
        kw.update(episode_s=int(episode_steps) * onnx_policy.control_dt_s, max_episode_steps=int(episode_steps))
    seeds = [int(s) for s in seeds]
    venv = gym.make_vec(env_id, num_envs=len(seeds), vectorization_mode="vector_entry_point", **kw)
    worst, steps = 0.0, 0
    try:
        obs, _ = venv.reset(seed=seeds)
        alive = np.ones(len(seeds), dtype=bool)
        start = np.ones(len(seeds), dtype=bool)
        if hasattr(py, "reset"):
            py.reset()
        while alive.any():
            a, _ = py.predict(obs, episode_start=start, deterministic=True)
            b, _ = onnx_policy.predict(obs, episode_start=start, deterministic=True)
            a = np.asarray(a, dtype=np.float32).reshape(len(seeds), -1)
            diff = np.abs(a - b).max(axis=1)
            worst = max(worst, float(diff[alive].max()))
            steps += int(alive.sum())
            obs, _, term, trunc, _ = venv.step(a)
            alive &= ~(term | trunc)
            start = term | trunc
    finally:
        venv.close()
    return ParityResult(str(source), condition, scenario, tuple(seeds), steps, worst, onnx_policy.n_state, precision)


def suite_parity(source, suite="standard", conditions=None, seeds_per_condition: int = 1, options=None,
                 precision: str = "split", progress=None):
    """:func:`parity` on conditions of a benchmark suite (all by default), each exported for its condition,
    on the first ``seeds_per_condition`` of its seeds. ``progress(result)`` is called after each."""
    from hyperloop_env.benchmark.suite import load_suite

    s = load_suite(suite)
    names = [c.name for c in s.conditions]
    wanted = names if conditions is None else list(conditions)
    unknown = [c for c in wanted if c not in names]
    if unknown:
        raise ValueError(f"unknown condition(s) {unknown} of suite {s.name}; choose from {', '.join(names)}")
    out = []
    for c in s.conditions:
        if c.name not in wanted:
            continue
        r = parity(source, s.env_id, c.rollout_kwargs(), c.scenario, c.seeds[:seeds_per_condition], options,
                   precision, condition=c.name)
        out.append(r)
        if progress is not None:
            progress(r)
    return out
