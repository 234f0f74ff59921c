"""Where an off-policy run's time goes (issue 22, point 4): SAC / TD3 of the RL protocol, a few settings side by side.

    python scripts/profile_off_policy.py [--algo sac] [--config agents/hyperparams/rl_protocol/sac_sensors.yml]
        [--steps 10000] [--rounds 2] [--variants protocol,ratio1,wide,threads2]

Each variant trains the config for ``--steps`` env steps (no evaluation, no checkpoints; ``learning_starts``
1,000 so that most steps update; the first 1,000 have none, so env-steps/s is a little above a long run's),
and the wall clock is split into the updates (SB3's ``model.train``: sampling the replay buffer, normalising
the batch, the gradient steps, the target networks' Polyak update), the vector env's ``step`` (the pods,
their passive twins, VecNormalize) and the rest (action selection, adding to the replay buffer, SB3's loop). The variants run interleaved, ``--rounds`` times, so that
a machine shared with other work slows them alike; the table gives each round. Variants:

* ``protocol``: the config as the protocol runs it (16 pods, 2 gradient steps per vector step: 1/8);
* ``ratio1``: SB3's default ratio, one gradient step per env step (16 gradient steps per vector step);
* ``wide``: the protocol's ratio with [256, 256] networks (SB3's default width for SAC);
* ``threads2``: the protocol's setting on 2 torch threads.

Written by hand (not cProfile): the split that matters is three wrapped calls, and cProfile's own overhead on
SB3's many small calls would distort it.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

VARIANTS = {
    "protocol": {},
    "ratio1": {"gradient_steps": None},  # None: n_envs (one gradient step per env step)
    "wide": {"policy_kwargs": "dict(net_arch=[256, 256])"},
    "threads2": {"threads": 2},
}


def _variants(text: str) -> list[str]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    bad = [n for n in names if n not in VARIANTS]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"unknown variant(s) {bad or text!r}; choose from {', '.join(VARIANTS)}")
    return names


def profile(algo: str, config: Path, steps: int, variant: str) -> dict:
    import torch

    from agents.train.cli import build_parser
    from agents.train.prepare import build_model, resolve_new_run

    args = build_parser().parse_args(["--algo", algo, "--config", str(config), "--seed", "0",
                                      "--timesteps", str(steps)])
    s = resolve_new_run(args)
    change = dict(VARIANTS[variant])
    threads = change.pop("threads", 1)
    if "gradient_steps" in change and change["gradient_steps"] is None:
        change["gradient_steps"] = s.hp["n_envs"]
    s.hp.update(change, learning_starts=min(1000, s.hp["learning_starts"]), eval_freq=0, checkpoint_freq=0)
    torch.set_num_threads(threads)
    venv, model = build_model(s)
    spent = {"train": 0.0, "env": 0.0}

    def timed(fn, key):
        def wrapper(*a, **k):
            t = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                spent[key] += time.perf_counter() - t
        return wrapper

    model.train = timed(model.train, "train")
    venv.step = timed(venv.step, "env")  # model.env is venv: SB3 calls its step (step_async + step_wait)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - t0
    venv.close()
    # num_timesteps: the steps taken, a whole number of vector steps (a little over ``steps``)
    return {"variant": variant, "wall_s": wall, "env_steps_per_s": model.num_timesteps / wall, "train_s": spent["train"],
            "env_s": spent["env"], "rest_s": wall - spent["train"] - spent["env"],
            "gradient_steps": s.hp["gradient_steps"], "n_envs": s.hp["n_envs"], "threads": threads}


def main(argv=None) -> int:
    from hyperloop_env.utils.cli import positive_int

    p = argparse.ArgumentParser(prog="profile_off_policy.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--algo", choices=("sac", "td3"), default="sac")
    p.add_argument("--config", type=Path, default=REPO / "agents/hyperparams/rl_protocol/sac_sensors.yml")
    p.add_argument("--steps", type=positive_int, default=10_000)
    p.add_argument("--rounds", type=positive_int, default=2)
    p.add_argument("--variants", type=_variants, default=list(VARIANTS))
    args = p.parse_args(argv)
    if not args.config.is_file():
        p.error(f"--config: no such file: {args.config}")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    load = os.getloadavg()[0]
    print(f"{args.algo} {args.config.name}, {args.steps} env steps per variant, {args.rounds} round(s); "
          f"load average {load:.1f} on {os.cpu_count()} CPUs", flush=True)
    print("| round | variant | n_envs | gradient steps / vector step | threads | env-steps/s | wall [s] | "
          "updates (model.train) | env step | rest |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in range(1, args.rounds + 1):
        for v in args.variants:
            o = profile(args.algo, args.config, args.steps, v)
            w = o["wall_s"]
            print(f"| {r} | {v} | {o['n_envs']} | {o['gradient_steps']} | {o['threads']} | "
                  f"{o['env_steps_per_s']:.0f} | {w:.1f} | {o['train_s'] / w:.1%} | {o['env_s'] / w:.1%} | "
                  f"{o['rest_s'] / w:.1%} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
