"""Benchmark comparison of controllers (classical and learned) on seeded scenarios.

``python -m hyperloop_env.benchmark --controllers passive,lead,lead_pd,skyhook,lqr
[--model PATH.zip ...] --env ID --scenarios ... --seeds N --out DIR`` writes
DIR/metrics.json, DIR/metrics.csv (a row per controller x scenario x seed, units in
the column names) and DIR/report.md with figures. The directory is written whole or
not at all (built in a temporary sibling, then renamed into place).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from . import POD_ID
from .envs.core import SCENARIOS
from .evaluation import EVAL_SEED_BASE, episode_metrics, rollout, summarize

DEFAULT_CONTROLLERS = ("passive", "lead", "lead_pd", "skyhook", "lqr")


def _progress(total, enabled):
    if not enabled:
        return None
    try:
        from tqdm.auto import tqdm

        return tqdm(total=total, desc="benchmark", unit="run")
    except ImportError:  # pragma: no cover
        return None


def make_baseline(name: str, env_id: str, env_kwargs: dict):
    """A classical controller from :mod:`baselines`, built on a probe env of the right kind."""
    import gymnasium as gym

    from baselines import make_controller

    kw = dict(env_kwargs)
    if name == "lqr":
        kw["observe"] = "state"  # full-state feedback; the tracks do not depend on the observation mode
    env = gym.make(env_id, **kw)
    try:
        ctrl = make_controller(name, env)
    finally:
        env.close()
    if getattr(ctrl, "observe", None) is None:
        try:
            ctrl.observe = kw.get("observe", "sensors")
        except AttributeError:
            pass
    return ctrl


def load_model_policy(path: str | os.PathLike, env_id: str, env_kwargs: dict):
    """A trained SB3 model as a policy (through :func:`agents.load_policy`, which restores normalisation)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"model file not found: {p}")
    from agents import load_policy

    return load_policy(p, env_id=env_id, env_kwargs=env_kwargs)


def _write_atomic_dir(out_dir: Path, build):
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=out_dir.parent))
    try:
        build(tmp)
        if out_dir.exists():
            old = out_dir.with_name(f".{out_dir.name}.old-{os.getpid()}")
            os.replace(out_dir, old)
            os.replace(tmp, out_dir)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def run_benchmark(policies: dict, env_id: str = POD_ID, env_kwargs: dict | None = None, scenarios=("roughness",),
                  seeds=None, out_dir=None, reference: str | None = "passive", progress: bool = True,
                  curve=None) -> dict:
    """Evaluate each policy on scenarios x seeds; write the report to ``out_dir`` (if given).

    ``policies`` maps a name to anything with ``predict`` (or to a baseline name
    string, built with :func:`make_baseline`). Returns the metrics dict (rows +
    summary) that metrics.json holds.
    """
    env_kwargs = dict(env_kwargs or {})
    seeds = list(seeds if seeds is not None else range(EVAL_SEED_BASE, EVAL_SEED_BASE + 5))
    scenarios = list(scenarios)
    for sc in scenarios:
        if sc not in SCENARIOS:
            raise ValueError(f"unknown scenario {sc!r}; choose from {', '.join(SCENARIOS)}")
    built = {}
    for name, pol in policies.items():
        built[name] = make_baseline(pol, env_id, env_kwargs) if isinstance(pol, str) else pol
    bar = _progress(len(built) * len(scenarios), progress)
    metrics, records = [], []
    t0 = time.perf_counter()
    for name, pol in built.items():
        for sc in scenarios:
            recs = rollout(pol, env_id, env_kwargs, sc, seeds, name=name)
            metrics.extend(episode_metrics(r, curve) for r in recs)
            records.extend(recs)
            if bar is not None:
                bar.update(1)
    if bar is not None:
        bar.close()
    elapsed = time.perf_counter() - t0
    ref = reference if reference in built else None
    summary = summarize(metrics, reference=ref)
    meta = {"env_id": env_id, "env_kwargs": env_kwargs, "controllers": list(built), "scenarios": scenarios,
            "seeds": seeds, "reference": ref, "elapsed_s": elapsed}
    result = {"meta": meta, "summary": summary, "rows": [m.row() for m in metrics]}
    if out_dir is not None:
        _write_atomic_dir(Path(out_dir), lambda d: _write_report(d, result, metrics, records, curve))
    return result


def _write_report(d: Path, result, metrics, records, curve):
    from . import report

    rows = result["rows"]
    with open(d / "metrics.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (d / "metrics.json").write_text(json.dumps(_jsonable(result), indent=2))
    figs = {}
    (d / "figures").mkdir()
    for sc in result["meta"]["scenarios"]:
        p1 = f"figures/psd_{sc}.png"
        report.plot_psds(metrics, sc, d / p1, curve)
        p2 = f"figures/time_{sc}.png"
        report.plot_time_responses(records, sc, d / p2)
        figs[sc] = {"PSD vs UTACV": p1, "time response": p2}
    figs["spread"] = "figures/seed_spread.png"
    report.plot_seed_spread(metrics, d / figs["spread"])
    report.write_markdown(d / "report.md", result["summary"], result["meta"], figs, result["meta"]["reference"])


def evaluate_summary(policy, env_id: str, env_kwargs: dict, scenarios=("roughness",), seeds=None) -> dict:
    """Small summary for use during training: mean Wk RMS, contacts, mean episode reward."""
    seeds = list(seeds if seeds is not None else range(EVAL_SEED_BASE, EVAL_SEED_BASE + 3))
    ms = []
    for sc in scenarios:
        ms.extend(episode_metrics(r) for r in rollout(policy, env_id, env_kwargs, sc, seeds, name="eval"))
    return {
        "wk_rms_m_s2": float(np.mean([m.wk_rms_m_s2 for m in ms])),
        "contacts": int(sum(m.contact for m in ms)),
        "mean_reward": float(np.mean([m.total_reward for m in ms])),
    }


def _parse_seeds(text: str) -> list[int]:
    """``N`` (N evaluation seeds from EVAL_SEED_BASE), ``a-b`` or ``a,b,c``."""
    text = text.strip()
    try:
        if "," in text:
            return [int(s) for s in text.split(",")]
        if "-" in text[1:]:
            a, b = text.split("-", 1)
            return list(range(int(a), int(b) + 1))
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seeds must be N, A-B or A,B,C; got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"--seeds must be >= 1, got {n}")
    return list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + n))


def build_parser():
    p = argparse.ArgumentParser(prog="python -m hyperloop_env.benchmark", description=__doc__.split("\n\n")[0])
    p.add_argument("--controllers", default=",".join(DEFAULT_CONTROLLERS),
                   help="comma-separated baselines (passive, lead, lead_pd, skyhook, lqr); '' for none")
    p.add_argument("--model", action="append", default=[], metavar="PATH.zip",
                   help="a trained SB3 model to include (repeatable; NAME=PATH names the row)")
    p.add_argument("--env", default=POD_ID)
    p.add_argument("--env-kwargs", default="{}", help="JSON dict of env arguments, e.g. '{\"actuators\": \"ideal\"}'")
    p.add_argument("--scenarios", default=",".join(SCENARIOS))
    p.add_argument("--seeds", type=_parse_seeds, default=_parse_seeds("5"))
    p.add_argument("--reference", default="passive", help="controller for paired differences")
    p.add_argument("--out", default="benchmark_out")
    p.add_argument("--no-progress", action="store_true")
    return p


def main(argv=None) -> int:
    import gymnasium as gym

    import hyperloop_env  # noqa: F401  (registers the ids)

    parser = build_parser()
    args = parser.parse_args(argv)
    if args.env not in gym.registry:
        ids = sorted(k for k in gym.registry if k.startswith("hyperloop_env/"))
        parser.error(f"unknown env id {args.env!r}; registered: {', '.join(ids)}")
    try:
        env_kwargs = json.loads(args.env_kwargs)
        if not isinstance(env_kwargs, dict):
            raise ValueError
    except ValueError:
        parser.error(f"--env-kwargs must be a JSON object, got {args.env_kwargs!r}")
    scenarios = [s for s in args.scenarios.split(",") if s]
    bad = [s for s in scenarios if s not in SCENARIOS]
    if bad:
        parser.error(f"unknown scenario(s) {bad}; choose from {', '.join(SCENARIOS)}")
    policies: dict = {}
    for name in [c for c in args.controllers.split(",") if c]:
        if name not in DEFAULT_CONTROLLERS:
            parser.error(f"unknown controller {name!r}; choose from {', '.join(DEFAULT_CONTROLLERS)}")
        policies[name] = name
    for spec in args.model:
        name, _, path = spec.rpartition("=")
        name = name or Path(path).stem
        try:
            policies[name] = load_model_policy(path, args.env, env_kwargs)
        except (FileNotFoundError, ValueError, OSError) as e:
            parser.error(f"cannot load model {path!r}: {e}")
    if not policies:
        parser.error("nothing to evaluate: give --controllers and/or --model")
    try:
        res = run_benchmark(policies, args.env, env_kwargs, scenarios, args.seeds, args.out,
                            reference=args.reference, progress=not args.no_progress)
    except ValueError as e:
        parser.error(str(e))
    print(f"benchmark: {len(res['rows'])} episodes in {res['meta']['elapsed_s']:.1f} s; "
          f"wrote {Path(args.out).resolve()}/report.md, metrics.json, metrics.csv")
    return 0


if __name__ == "__main__":
    sys.exit(main())
