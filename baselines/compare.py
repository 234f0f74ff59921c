"""Quick comparison of the baselines: Wk-weighted r.m.s. body acceleration per controller.

``python -m baselines.compare [--env ID] [--actuators ideal] [--scenario roughness] [--seeds 16]``
prints one line per controller (Wk r.m.s. and plain r.m.s. of the body acceleration
over all corners and seeds, peak travel, smallest gap, episodes ended early). The
full benchmark with reports is :mod:`hyperloop_env.benchmark`; this is the few-second
check behind the numbers quoted in the controllers' docstrings.
"""

from __future__ import annotations

import argparse
import dataclasses

import gymnasium as gym
import numpy as np

import hyperloop_env
from hyperloop_env.metrics.criteria import weighted_rms

from .controllers import make_controller

__all__ = ["BaselineScore", "score", "main"]


@dataclasses.dataclass(frozen=True)
class BaselineScore:
    controller: str
    observe: str
    wk_rms_m_s2: float
    rms_m_s2: float
    max_travel_m: float
    min_gap_m: float
    ended_early: int


def score(name: str, env_id: str = hyperloop_env.POD_ID, seeds=range(16), options: dict | None = None,
          **env_kwargs) -> BaselineScore:
    """Run ``name`` for one episode per seed side by side (native vector env) and score it."""
    seeds = [int(s) for s in seeds]
    n = len(seeds)
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **env_kwargs)
    try:
        ctrl = make_controller(name, venv, **(options or {}))
        obs, _ = venv.reset(seed=seeds)
        T = venv.unwrapped.max_episode_steps
        acc, travel, gap = [], [], []
        alive = np.ones(n, bool)
        lengths = np.full(n, T)
        start = np.ones(n, bool)
        for t in range(T):
            a, _ = ctrl.predict(obs, episode_start=start)
            start[:] = False
            obs, _, term, trunc, info = venv.step(a)
            acc.append(info["body_acc_m_s2"])
            travel.append(info["suspension_travel_m"])
            gap.append(info["air_gap_m"])
            ended = (term | trunc) & alive
            lengths[ended] = t + 1
            alive &= ~ended
            if not alive.any():
                break
        acc, travel, gap = (np.array(x) for x in (acc, travel, gap))  # (T, n, n_c)
        fs = 1.0 / venv.unwrapped.control_dt_s
        wk2, raw2, peak_x, low_h = [], [], 0.0, np.inf
        for i in range(n):
            L = int(lengths[i])
            wk2.append(np.mean(weighted_rms(acc[:L, i].T, fs, kind="wk") ** 2))
            raw2.append(np.mean(acc[:L, i] ** 2))
            peak_x = max(peak_x, float(np.abs(travel[:L, i]).max()))
            low_h = min(low_h, float(gap[:L, i].min()))
        return BaselineScore(name, ctrl.observe, float(np.sqrt(np.mean(wk2))), float(np.sqrt(np.mean(raw2))),
                             peak_x, low_h, int(np.sum(lengths < T)))
    finally:
        venv.close()


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default=hyperloop_env.POD_ID)
    p.add_argument("--actuators", default="ideal", choices=["ideal", "physical"])
    p.add_argument("--observe", default="state", choices=["state", "sensors"])
    p.add_argument("--scenario", default="roughness")
    p.add_argument("--seeds", type=int, default=16)
    p.add_argument("--controllers", default="passive,lead,lead_pd,skyhook,lqr")
    args = p.parse_args(argv)
    print(f"{args.env}, actuators={args.actuators}, observe={args.observe}, scenario={args.scenario}, "
          f"{args.seeds} seeds")
    print(f"{'controller':10s} {'Wk rms':>8s} {'rms':>8s} {'travel':>8s} {'gap':>8s} ended")
    for name in [c for c in args.controllers.split(",") if c]:
        observe = "state" if name == "lqr" else args.observe
        s = score(name, args.env, range(args.seeds), actuators=args.actuators, observe=observe,
                  scenario=args.scenario)
        print(f"{name:10s} {s.wk_rms_m_s2:8.3f} {s.rms_m_s2:8.3f} {s.max_travel_m * 1e3:6.1f}mm "
              f"{s.min_gap_m * 1e3:6.1f}mm {s.ended_early}")


if __name__ == "__main__":
    main()
