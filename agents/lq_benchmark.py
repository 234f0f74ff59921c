"""The LQ benchmark: SAC against the optimal LQR on the linear quarter suspension.

``python -m agents.lq_benchmark --model runs/sac_linear_quarter/model.zip [--seeds 10] [--out FILE.json]``

The problem: ``hyperloop_env/QuarterSuspension-v1`` with ``linear=True`` (eq. 10),
``observe="state"`` and ideal actuators (no lag, no dissipativity constraint), with
effort weights at which the optimal LQR never reaches the action bounds
(:data:`LQ_ENV_KWARGS`), on ``roughness``. Its per-step cost (minus the reward) is exactly quadratic
in the state and the action, and :class:`baselines.LQRController` with ``cost="reward"``
minimises exactly that cost on the env's own discrete dynamics (RK4, ``rk4_map``): the
optimum of the problem for a white disturbance, the reference SAC is held to (target:
SAC's cost within 10 % of LQR's). Compared per step (mean cost over an episode), so that
an episode cut short by a termination cannot look cheaper; terminations are counted.
Held-out seeds from 1,000,000.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from .policy import load_policy

LQ_ENV_ID = "hyperloop_env/QuarterSuspension-v1"
#: ideal actuators, and effort and damper weights of 10 (instead of 0.01 and 0) so that the
#: optimal LQR never reaches the action bounds (largest command 0.85 over 10 seeds). With the
#: default weights the free damper's optimal command sat at its bound 26 % of the time, the
#: clipped LQR was no longer the optimum, and SAC beat it by half; a 10x wider damper range
#: instead keeps the weights but shrinks the optimal actions to ~0.05, below SAC's
#: exploration noise (it had not learnt them after 30k steps).
LQ_ENV_KWARGS = {"linear": True, "observe": "state", "actuators": "ideal", "effort_weight": 10.0,
                 "damper_weight": 10.0}


def run(model_path: str | None, seeds: int = 10, scenario: str = "roughness") -> dict:
    import gymnasium as gym

    import hyperloop_env  # noqa: F401
    from baselines import make_controller
    from hyperloop_env.metrics import evaluation
    from hyperloop_env.metrics import stats

    probe = gym.make(LQ_ENV_ID, **LQ_ENV_KWARGS)
    policies = {"lqr (cost=reward, optimal)": make_controller("lqr", probe, cost="reward"),
                "lqr (default baseline)": make_controller("lqr", probe),
                "passive": make_controller("passive", probe)}
    if model_path:
        policies = {"sac": load_policy(model_path, env_id=LQ_ENV_ID, env_kwargs=LQ_ENV_KWARGS), **policies}
    seed_list = list(range(evaluation.EVAL_SEED_BASE, evaluation.EVAL_SEED_BASE + int(seeds)))
    out = {"env_id": LQ_ENV_ID, "env_kwargs": LQ_ENV_KWARGS, "scenario": scenario, "seeds": seed_list, "rows": {}}
    for name, pol in policies.items():
        recs = evaluation.rollout(pol, LQ_ENV_ID, LQ_ENV_KWARGS, scenario, seed_list, name=name)
        cost = np.array([-np.mean(r.reward) for r in recs])
        wk = np.array([evaluation.episode_metrics(r).wk_rms_m_s2 for r in recs])
        m, h = stats.mean_ci(cost)
        out["rows"][name] = {"cost_per_step": float(m), "ci95": float(h), "per_seed": cost.tolist(),
                             "terminations": int(sum(r.termination != "time_limit" for r in recs)),
                             "wk_rms_m_s2": float(wk.mean())}
    ref = out["rows"]["lqr (cost=reward, optimal)"]["per_seed"]
    for row in out["rows"].values():
        ratio = np.array(row["per_seed"]) / np.array(ref)
        row["vs_lqr"] = float(np.mean(ratio))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.lq_benchmark", description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", help="SB3 model zip trained on the LQ problem (agents/hyperparams/sac_linear_quarter.yml)")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--out", help="write the results as JSON here")
    args = ap.parse_args(argv)
    res = run(args.model, args.seeds)
    print(f"LQ benchmark: {LQ_ENV_ID} {LQ_ENV_KWARGS}, roughness, {args.seeds} held-out seeds")
    print("| controller | cost per step (mean ± 95 % CI) | cost / optimal LQR's (paired mean) | terminations | Wk RMS [m/s²] |")
    print("|---|---|---|---|---|")
    for name, r in res["rows"].items():
        print(f"| {name} | {r['cost_per_step']:.4g} ± {r['ci95']:.2g} | {r['vs_lqr']:.3f} | {r['terminations']} | "
              f"{r['wk_rms_m_s2']:.3f} |")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(res, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
