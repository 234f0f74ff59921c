"""Speed and memory benchmark: ``python -m hyperloop_env.speed [--out FILE.json]``.

Everything is measured side by side in one run against Gymnasium's own envs, and
reported as ratios (the machines are noisy; absolute figures drift):

* physics: one control step of the 3-DOF pod (compiled kernel, substeps included)
  vs one ``step()`` of Gymnasium's unwrapped Pendulum-v1 (target: ratio >= 1);
* batched physics: pod-steps/s over 1024 pods vs CartPoleVectorEnv env-steps/s at
  1024 envs (target >= 0.1);
* env: ``gym.make`` HyperloopPod-v1 (default wrappers) vs ``gym.make`` Pendulum-v1
  (target >= 1);
* vector env: ``make_vec`` at 1024 envs vs CartPoleVectorEnv at 1024 (target >= 0.1),
  as best-of-windows rates and as the median of interleaved rounds (a pod window, then a
  CartPole window; see :func:`interleaved_ratios`), and its resident memory (target
  < 200 MB), measured in fresh subprocesses.

``--loaded`` then measures the env ratios again with ``--load-procs`` (default 2) CPU-bound
processes of its own running (a busy shared machine: the target is the vector env at
>= 0.07x CartPoleVectorEnv on 2 cores with two such processes), stops them, and prints
the quiet and loaded figures side by side, with how the vector env's kernel chose
between its serial and parallel modes (:mod:`hyperloop_env.envs.adaptive`).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import numpy as np

from hyperloop_env.utils.cli import bounded_int
from hyperloop_env.utils.outdir import OutputDirError, check_output_file, write_output_file


def _window(fn, seconds, chunk=20):
    """Calls per second of ``fn`` over one window of at least ``seconds`` (in chunks of ``chunk`` calls)."""
    n, t0 = 0, time.perf_counter()
    while True:
        for _ in range(chunk):
            fn()
        n += chunk
        dt = time.perf_counter() - t0
        if dt > seconds:
            return n / dt


def _rate(fn, min_time=1.0, batch=1):
    """Calls per second of ``fn`` (best of 3 windows of at least ``min_time`` / 3 each)."""
    fn()
    return max(_window(fn, min_time / 3, chunk=50) for _ in range(3)) * batch


def interleaved_ratios(fa, fb, rounds=7, seconds=0.25, before_a=None):
    """Per-round ratio rate(fa) / rate(fb), the two measured in adjacent windows of each round.

    On a shared machine the speed drifts by tens of percent between phases; a ratio of
    two windows measured back to back is less exposed to that than rates taken far apart.
    ``before_a`` runs before each window of ``fa`` (untimed).
    """
    fa()
    fb()
    out = []
    for _ in range(rounds):
        if before_a is not None:
            before_a()
        a = _window(fa, seconds)
        out.append(a / _window(fb, seconds))
    return out


def _gym_single(env_id, **kw):
    import gymnasium as gym

    env = gym.make(env_id, **kw)
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, dtype=np.float32) if env.action_space.shape else 0
    state = {"env": env}

    def step():
        _, _, te, tr, _ = env.step(a)
        if te or tr:
            env.reset()

    return step, state


def bench_physics(n_envs=1024):
    import gymnasium as gym

    from hyperloop_env.model import physics as ph

    out = {}
    pend = gym.make("Pendulum-v1").unwrapped
    pend.reset(seed=0)
    pa = np.zeros(1, dtype=np.float32)
    out["pendulum_unwrapped_steps_s"] = _rate(lambda: pend.step(pa))
    p = ph.pod_param_vector()
    for B, key, fn in ((1, "pod_kernel_steps_s", ph.pod_step_serial), (n_envs, "pod_kernel_batched_pod_steps_s", ph.pod_step_parallel)):
        st = np.zeros((B, 12))
        st[:, 1] = 150.0
        args = (st, np.full(B, 150.0), np.zeros(B), np.zeros((B, 4)), np.tile(p, (B, 1)), np.zeros((B, 3400)),
                np.zeros(B), np.full(B, 0.25), np.zeros((B, 16)), 0.005, 4, np.zeros((B, ph.n_signals(2))))
        out[key] = _rate(lambda: fn(*args), batch=B)
    from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

    cp = CartPoleVectorEnv(num_envs=n_envs)
    cp.reset(seed=0)
    ca = np.ones(n_envs, dtype=np.int64)
    out["cartpole_vector_env_steps_s"] = _rate(lambda: cp.step(ca), batch=n_envs)
    return out


def bench_envs(n_envs=1024):
    import gymnasium as gym

    import hyperloop_env

    out = {}
    pend, _ = _gym_single("Pendulum-v1")
    out["pendulum_make_steps_s"] = _rate(pend)
    step, _ = _gym_single(hyperloop_env.POD_ID)
    out["pod_env_make_steps_s"] = _rate(step)
    out["pod_env_vs_pendulum_round_ratios"] = interleaved_ratios(step, pend)
    step, _ = _gym_single(hyperloop_env.QUARTER_ID)
    out["quarter_env_make_steps_s"] = _rate(step)
    v = gym.make_vec(hyperloop_env.POD_ID, num_envs=n_envs, vectorization_mode="vector_entry_point")
    v.reset(seed=0)
    A = np.zeros((n_envs, 4), dtype=np.float32)
    out["pod_vector_env_steps_s"] = _rate(lambda: v.step(A), batch=n_envs)
    # over whole episodes: 1100 steps include every pod's autoreset (a new roughness track each),
    # which a best-of-windows rate can miss (the 1024 episodes end together)
    v.reset(seed=1)
    v.step(A)
    t0 = time.perf_counter()
    for _ in range(1100):
        v.step(A)
    out["pod_vector_env_steps_s_with_resets"] = 1100 * n_envs / (time.perf_counter() - t0)
    from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

    cp = CartPoleVectorEnv(num_envs=n_envs)
    cp.reset(seed=0)
    ca = np.ones(n_envs, dtype=np.int64)
    out["cartpole_vector_env_steps_s"] = _rate(lambda: cp.step(ca), batch=n_envs)
    # each round: a fresh episode of the pods (reset untimed; a window is ~400 of its 1000 steps), then CartPole
    seeds = iter(range(100, 200))
    out["vector_env_vs_cartpole_round_ratios"] = interleaved_ratios(
        lambda: v.step(A), lambda: cp.step(ca), before_a=lambda: v.reset(seed=next(seeds)))
    return out


_RSS_SCRIPT = """
import resource, numpy as np, gymnasium as gym, hyperloop_env
v = gym.make_vec(hyperloop_env.POD_ID, num_envs={n}, vectorization_mode="vector_entry_point")
v.reset(seed=0)
A = np.zeros(({n}, 4), dtype=np.float32)
for _ in range(1200):
    v.step(A)
import gc
from numba.core.registry import CPUDispatcher
compiled = sum(max(len(d.overloads) - sum(d.stats.cache_hits.values()), 0) for d in gc.get_objects()
               if isinstance(d, CPUDispatcher))  # overloads not loaded from the on-disk cache
try:  # the split of the resident set now: anonymous (ours) vs file-backed (shared libraries, mostly LLVM)
    st = dict(l.split(":", 1) for l in open("/proc/self/status").read().splitlines() if ":" in l)
    split = "%d/%d" % (int(st["RssAnon"].split()[0]) // 1024, int(st["RssFile"].split()[0]) // 1024)
except (OSError, KeyError, ValueError):
    split = "n/a"
print(compiled, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, split)
"""


def bench_memory(n_envs=1024):
    """Peak resident memory [MB] of fresh processes running the vector env (compiled kernels cached).

    Measured in two processes after a warm-up one, and both reported. About half of the
    resident set is file-backed: pages of shared libraries, ~70 MB of them numba's LLVM,
    mapped in even when every kernel loads from the cache. On this machine a process now
    and then peaks ~70 MB higher; each process says how many kernels it compiled (an
    in-process compilation costs about that much) and its anonymous/file-backed split.
    """
    subprocess.run([sys.executable, "-c", _RSS_SCRIPT.format(n=4)], check=True, capture_output=True)  # warm cache
    out, misses, splits = [], [], []
    for _ in range(2):
        r = subprocess.run([sys.executable, "-c", _RSS_SCRIPT.format(n=n_envs)], check=True, capture_output=True,
                           text=True)
        compiled, rss, split = r.stdout.strip().splitlines()[-1].split()
        out.append(float(rss))
        misses.append(int(compiled))
        splits.append(split)
    # a kernel compiled in the measuring process (a cache miss) costs ~60 MB of LLVM memory: say so
    return {"pod_vector_env_peak_rss_mb_first": out[0], "pod_vector_env_peak_rss_mb": out[1],
            "pod_vector_env_kernels_compiled_in_process": misses, "pod_vector_env_rss_anon_file_mb": splits}


_LOAD_SCRIPT = "import time\nwhile True:\n    sum(range(10000))\n"


class cpu_load:
    """``with cpu_load(n):`` runs ``n`` CPU-bound Python processes for the block's duration."""

    def __init__(self, n: int):
        self.n = int(n)
        self.procs = []

    def __enter__(self):
        self.procs = [subprocess.Popen([sys.executable, "-c", _LOAD_SCRIPT], stdin=subprocess.DEVNULL,
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for _ in range(self.n)]
        time.sleep(0.5)  # let them start (a fresh interpreter takes ~50 ms)
        return self

    def __exit__(self, *exc):
        for p in self.procs:
            p.kill()
        for p in self.procs:
            p.wait()
        return False


def bench_env_ratios(n_envs=1024, rounds=7):
    """The env ratios alone (interleaved rounds and best-of-windows), for the quiet/loaded comparison."""
    import gymnasium as gym
    from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

    import hyperloop_env

    out = {}
    pend, _ = _gym_single("Pendulum-v1")
    step, _ = _gym_single(hyperloop_env.POD_ID)
    out["gym_make_round_ratios"] = interleaved_ratios(step, pend, rounds=rounds)
    v = gym.make_vec(hyperloop_env.POD_ID, num_envs=n_envs, vectorization_mode="vector_entry_point")
    v.reset(seed=0)
    A = np.zeros((n_envs, 4), dtype=np.float32)
    cp = CartPoleVectorEnv(num_envs=n_envs)
    cp.reset(seed=0)
    ca = np.ones(n_envs, dtype=np.int64)
    seeds = iter(range(100, 200))
    out["vector_round_ratios"] = interleaved_ratios(lambda: v.step(A), lambda: cp.step(ca),
                                                    before_a=lambda: v.reset(seed=next(seeds)), rounds=rounds)
    out["vector_env_steps_s"] = _rate(lambda: v.step(A), batch=n_envs)
    out["cartpole_vector_env_steps_s"] = _rate(lambda: cp.step(ca), batch=n_envs)
    kernel = v.unwrapped.core._step_out_fn
    out["kernel_choice"] = kernel.stats() if hasattr(kernel, "stats") else {"mode": "fixed"}
    v.close()
    return out


def run_loaded(n_envs=1024, load_procs=2, rounds=7) -> dict:
    """Quiet, then with ``load_procs`` CPU-bound processes: the env ratios side by side."""
    quiet = bench_env_ratios(n_envs, rounds)
    with cpu_load(load_procs):
        loaded = bench_env_ratios(n_envs, rounds)
    return {"quiet": quiet, "loaded": loaded, "load_procs": load_procs}


def print_loaded(res: dict) -> None:
    q, l = res["quiet"], res["loaded"]

    def med(x):
        return f"{float(np.median(x)):.3f} ({min(x):.3f}–{max(x):.3f})"

    print(f"| ratio, median of interleaved rounds (lowest–highest) | quiet | {res['load_procs']} CPU-bound "
          f"processes | target quiet / loaded |")
    print("|---|---|---|---|")
    print(f"| vector env (pods) vs CartPoleVectorEnv | {med(q['vector_round_ratios'])} | "
          f"{med(l['vector_round_ratios'])} | >= 0.1 / >= 0.07 |")
    print(f"| gym.make HyperloopPod vs gym.make Pendulum-v1 | {med(q['gym_make_round_ratios'])} | "
          f"{med(l['gym_make_round_ratios'])} | >= 1 / >= 1 |")
    print(f"| vector env, best-of-windows env-steps/s | {q['vector_env_steps_s']:,.0f} | "
          f"{l['vector_env_steps_s']:,.0f} | |")
    print(f"| CartPoleVectorEnv, best-of-windows env-steps/s | {q['cartpole_vector_env_steps_s']:,.0f} | "
          f"{l['cartpole_vector_env_steps_s']:,.0f} | |")
    for name, d in (("quiet", q), ("loaded", l)):
        k = d["kernel_choice"]
        if "calls" in k:
            print(f"\nvector env kernel, {name}: {k['calls']['parallel']} parallel / {k['calls']['serial']} serial "
                  f"steps, {k['switches']} switches, now {k['current']}")


#: ceilings of the command line (documented in --help)
MAX_N_ENVS = 16384
MAX_ROUNDS = 1000
MAX_LOAD_PROCS = 64


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m hyperloop_env.speed", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", help="write the figures as JSON to this file (checked before any work: an existing "
                                  "file is not replaced without --overwrite; a directory is refused)")
    ap.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    ap.add_argument("--n-envs", type=bounded_int("--n-envs", MAX_N_ENVS), default=1024,
                    help=f"envs of the batched measurements (default 1024, at most {MAX_N_ENVS})")
    ap.add_argument("--loaded", action="store_true",
                    help="only the env ratios, quiet and then with --load-procs CPU-bound processes, side by side")
    ap.add_argument("--load-procs", type=bounded_int("--load-procs", MAX_LOAD_PROCS), default=2,
                    help=f"CPU-bound processes for --loaded (default 2, at most {MAX_LOAD_PROCS})")
    ap.add_argument("--rounds", type=bounded_int("--rounds", MAX_ROUNDS), default=7,
                    help=f"interleaved rounds per ratio (default 7, at most {MAX_ROUNDS})")
    args = ap.parse_args(argv)
    if args.out is not None:
        try:
            check_output_file(args.out, args.overwrite)
        except OutputDirError as e:
            ap.error(str(e))
    elif args.overwrite:
        ap.error("--overwrite applies to --out FILE, and no --out was given")

    def write(obj) -> None:
        if args.out is not None:
            write_output_file(args.out, json.dumps(obj, indent=2))

    if args.loaded:
        res = run_loaded(args.n_envs, args.load_procs, args.rounds)
        print_loaded(res)
        write(res)
        return 0
    res = {}
    res.update(bench_physics(args.n_envs))
    env = bench_envs(args.n_envs)
    res["cartpole_vector_env_steps_s_2"] = env.pop("cartpole_vector_env_steps_s")
    res.update(env)
    res.update(bench_memory(args.n_envs))
    cp = 0.5 * (res["cartpole_vector_env_steps_s"] + res["cartpole_vector_env_steps_s_2"])
    ratios = {
        "physics step vs Pendulum-v1 unwrapped step (target >= 1)": res["pod_kernel_steps_s"] / res["pendulum_unwrapped_steps_s"],
        "batched physics (1024) vs CartPoleVectorEnv (1024) (target >= 0.1)": res["pod_kernel_batched_pod_steps_s"] / cp,
        "gym.make HyperloopPod-v1 vs gym.make Pendulum-v1 (target >= 1)": res["pod_env_make_steps_s"] / res["pendulum_make_steps_s"],
        "gym.make QuarterSuspension-v1 vs gym.make Pendulum-v1": res["quarter_env_make_steps_s"] / res["pendulum_make_steps_s"],
        "vector env (1024) vs CartPoleVectorEnv (1024) (target >= 0.1)": res["pod_vector_env_steps_s"] / cp,
        "vector env (1024), 1100 steps with autoresets, vs CartPoleVectorEnv (1024)":
            res["pod_vector_env_steps_s_with_resets"] / cp,
    }
    rr = res["pod_env_vs_pendulum_round_ratios"]
    ratios[f"gym.make HyperloopPod-v1 vs gym.make Pendulum-v1, {len(rr)} interleaved rounds: median (target >= 1)"] = \
        float(np.median(rr))
    ratios["  the same, lowest and highest round "] = (float(min(rr)), float(max(rr)))
    rr = res["vector_env_vs_cartpole_round_ratios"]
    ratios[f"vector env (1024) vs CartPoleVectorEnv (1024), {len(rr)} interleaved rounds: median (target >= 0.1)"] = \
        float(np.median(rr))
    ratios["  the same, lowest and highest round"] = (float(min(rr)), float(max(rr)))
    print("| measurement | steps/s |")
    print("|---|---|")
    for k, v in res.items():
        if not isinstance(v, float) or k.endswith("_mb") or k.endswith("_first"):
            continue
        print(f"| {k} | {v:,.0f} |")
    print(f"| pod vector env peak RSS at {args.n_envs} envs (target < 200 MB), two fresh processes | "
          f"{res['pod_vector_env_peak_rss_mb_first']:.0f} MB, {res['pod_vector_env_peak_rss_mb']:.0f} MB "
          f"(anonymous/file-backed at exit: {', '.join(res['pod_vector_env_rss_anon_file_mb'])} MB; kernels compiled "
          f"in process: {res['pod_vector_env_kernels_compiled_in_process']}) |")
    print()
    print("| ratio (same run) | value |")
    print("|---|---|")
    for k, v in ratios.items():
        print(f"| {k} | {v:.2f} |" if isinstance(v, float) else f"| {k} | {v[0]:.2f}–{v[1]:.2f} |")
    write({"rates": res, "ratios": ratios})
    return 0


if __name__ == "__main__":
    sys.exit(main())
