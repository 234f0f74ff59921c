"""How much a controller with the pod's sensors could gain over LQG: the full-state designs without preview.

A sensor-only policy cannot beat what full state and constraint handling give without the
guideway preview. This prints the Wk RMS [m/s²] of lqg, the tuned full-state lqr, the preview
LQR and the MPC with ``preview_s=0`` (their design, their damper law and, for MPC, their
constraints, without the track ahead) on four conditions, the mean over five seeds that the
suite does not use (1,000,100 to 1,000,104). docs/benchmarks.md, "What the policy is".

    python scripts/headroom_without_preview.py
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import hyperloop_env
from baselines.mpc import MPC
from baselines.preview_control import PreviewLQR
from hyperloop_env.benchmark.engine import make_baseline
from hyperloop_env.metrics.evaluation import episode_metrics, rollout

CONDITIONS = {"nominal": {}, "speed_250": {"speed_m_s": 250.0}, "roughness_x4": {"roughness_A_m": 4e-6},
              "speed_50": {"speed_m_s": 50.0}}
SEEDS = list(range(1_000_100, 1_000_105))


def wk(policy, kw) -> float:
    return float(np.mean([episode_metrics(r).wk_rms_m_s2
                          for r in rollout(policy, hyperloop_env.POD_ID, kw, "roughness", SEEDS)]))


def without_preview(cls, kw):
    env = gym.make(hyperloop_env.POD_ID, **dict(kw, observe="state", preview_s=0.5))
    try:
        policy = cls(env, preview_s=0.0)
    finally:
        env.close()
    policy.observe, policy.env_overrides = "state", {"preview_s": 0.5}
    return policy


def main() -> None:
    print("condition       lqg     lqr     preview_lqr(0 s)  mpc(0 s)")
    for name, cond in CONDITIONS.items():
        kw = dict(cond, actuators="physical")
        row = [wk(make_baseline(c, hyperloop_env.POD_ID, kw), kw) for c in ("lqg", "lqr")]
        row += [wk(without_preview(cls, kw), kw) for cls in (PreviewLQR, MPC)]
        print(f"{name:14s}" + "".join(f"  {x:.4f}" for x in row), flush=True)


if __name__ == "__main__":
    main()
