"""Benchmark comparison of controllers (classical and learned) on seeded scenarios.

``python -m hyperloop_env.benchmark --controllers passive,lead,lead_pd,skyhook,lqr
[--model PATH.zip ...] --env ID --scenarios ... --seeds N --out DIR`` writes
DIR/metrics.json, DIR/metrics.csv (a row per controller x scenario x seed, units in
the column names) and DIR/report.md with figures. The directory is written whole or
not at all (built in a temporary sibling, then renamed into place).

``--backend local`` (a process pool) or ``--backend ray [--address auto|HOST:PORT]``
spreads the (controller, scenario) pairs over workers; each pair is the same
:func:`~hyperloop_env.evaluation.rollout` as in the default serial loop, and the
results are put back in the serial order, so metrics.json (but for ``elapsed_s``)
and the report are the same (see docs/distributed.md).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import os
import pickle
import sys
import time
from pathlib import Path

import numpy as np

from . import POD_ID, plugins
from .envs.core import SCENARIOS
from .outdir import HELP_TEXT as _OUT_HELP
from .outdir import OutputDir, OutputDirError
from .evaluation import EVAL_SEED_BASE, episode_metrics, parse_seed_spec, rollout, summarize

DEFAULT_CONTROLLERS = ("passive", "lead", "lead_pd", "skyhook", "lqr", "lqg", "preview_lqr", "mpc")
BACKENDS = ("serial", "local", "ray")


def _progress(total, enabled):
    if not enabled:
        return None
    try:
        from tqdm.auto import tqdm

        return tqdm(total=total, desc="benchmark", unit="run")
    except ImportError:  # pragma: no cover
        return None


def make_baseline(name: str, env_id: str, env_kwargs: dict):
    """A classical controller by name (from :mod:`hyperloop_env.plugins`), built on a probe env of the right kind.

    The controller's registered observation mode (``lqr``: full state) overrides the
    env's; the tracks do not depend on the observation mode.
    """
    import gymnasium as gym

    entry = plugins.controller_entry(name)
    kw = dict(env_kwargs)
    if entry.observe is not None:
        kw["observe"] = entry.observe
    overrides = dict(entry.env_overrides)
    kw.update(overrides)
    env = gym.make(env_id, **kw)
    try:
        ctrl = entry.factory(env)
    finally:
        env.close()
    for attr, value in (("observe", kw.get("observe", "sensors")), ("env_overrides", overrides)):
        if getattr(ctrl, attr, None) is None:
            try:
                setattr(ctrl, attr, value)
            except AttributeError:
                pass
    return ctrl


def load_model_policy(path: str | os.PathLike, env_id: str, env_kwargs: dict, **options):
    """A trained model as a policy, through the registered model loader (``agents.load_policy``,
    which restores the saved normalisation)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"model file not found: {p}")
    return plugins.load_model(p, env_id=env_id, env_kwargs=env_kwargs, **options)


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
                  curve=None, backend: str = "serial", address: str | None = None,
                  max_workers: int | None = None, overwrite: bool = False, extra_meta: dict | None = None) -> dict:
    """Evaluate each policy on scenarios x seeds; write the report to ``out_dir`` (if given).

    ``policies`` maps a name to anything with ``predict`` (or to a baseline name
    string, built with :func:`make_baseline`, or a :class:`ModelSpec`). Returns the
    metrics dict (rows + summary) that metrics.json holds.

    ``backend``: "serial" (the in-process loop), "local" (a process pool of
    ``max_workers``, default one per CPU) or "ray" (``ray.init(address=address)``,
    or a local Ray instance of ``max_workers`` CPUs). The parallel backends
    evaluate each (controller, scenario) pair in a worker: baseline names and
    model specs are built there, other policies must be picklable.

    ``out_dir``: a path (checked before any work and locked while the benchmark runs,
    see :mod:`hyperloop_env.outdir`; ``overwrite`` as there) or an
    :class:`~hyperloop_env.outdir.OutputDir` the caller already holds (a training run's
    directory, where the report lands beside the model).

    ``extra_meta``: entries added to the report's meta, e.g. ``seeds_disjoint_from_training``
    from a caller that knows the training seeds (the report's seed sentence reads it).
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose from {', '.join(BACKENDS)}")
    if max_workers is not None and (not isinstance(max_workers, int) or max_workers < 1):
        raise ValueError(f"max_workers must be an integer >= 1, got {max_workers!r}")
    if reference == "passive" and "passive" not in policies:
        reference = None  # the default reference, when passive is not evaluated: no paired differences
    if reference is not None and reference not in policies:
        raise ValueError(f"reference {reference!r} is not among the controllers evaluated ({', '.join(policies)}); "
                         "pass one of them or None")
    args = (policies, env_id, env_kwargs, scenarios, seeds)
    rest = (reference, progress, curve, backend, address, max_workers, dict(extra_meta or {}))
    if out_dir is None or isinstance(out_dir, OutputDir):
        return _run_benchmark(*args, out_dir, *rest)
    with OutputDir(out_dir, "benchmark", overwrite=overwrite) as od:
        return _run_benchmark(*args, od, *rest)


def _run_benchmark(policies, env_id, env_kwargs, scenarios, seeds, out, reference, progress, curve, backend,
                   address, max_workers, extra_meta) -> dict:
    env_kwargs = dict(env_kwargs or {})
    seeds = list(seeds if seeds is not None else range(EVAL_SEED_BASE, EVAL_SEED_BASE + 5))
    scenarios = list(scenarios)
    for sc in scenarios:
        if sc not in SCENARIOS:
            raise ValueError(f"unknown scenario {sc!r}; choose from {', '.join(SCENARIOS)}")
    ood = out_of_distribution(policies, env_id, env_kwargs, scenarios)  # before the work: a bad model fails here
    if backend != "serial":
        built = dict(policies)  # names and specs are built in the workers
        bar = _progress(len(built) * len(scenarios), progress)
        t0 = time.perf_counter()
        metrics, records = _evaluate_parallel(built, env_id, env_kwargs, scenarios, seeds, curve, backend, address,
                                              max_workers, bar)
    else:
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
            "observations": {name: observation_label(pol, env_kwargs) for name, pol in policies.items()},
            "out_of_distribution": ood,
            "seeds": seeds, "reference": ref, "elapsed_s": elapsed, **extra_meta}
    result = {"meta": meta, "summary": summary, "rows": [m.row() for m in metrics]}
    if out is not None:
        out.stage(lambda d: _write_report(d, result, metrics, records, curve))
    return result


def out_of_distribution(policies: dict, env_id: str, env_kwargs: dict, scenarios) -> dict:
    """``{name: {scenario: [reasons]}}`` for the policies that can tell where they were trained
    (an ``out_of_distribution(env_id, env_kwargs)`` method, as loaded models have); others are left out."""
    import warnings

    out = {}
    for name, pol in policies.items():
        if isinstance(pol, ModelSpec):  # evaluated in a worker; its record is read here
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the CLI warned when it checked the model
                pol = load_model_policy(pol.path, env_id, env_kwargs, **dict(pol.options))
        check = getattr(pol, "out_of_distribution", None)
        if not callable(check):
            continue
        out[name] = {sc: list(check(env_id, {**env_kwargs, "scenario": sc})) for sc in scenarios}
    return out


def observation_label(policy, env_kwargs: dict) -> str:
    """What a controller observes, for the report: "sensors", "state", plus any guideway preview."""
    if isinstance(policy, str):
        try:
            entry = plugins.controller_entry(policy)
        except ValueError:
            return "?"
        observe, overrides = entry.observe, dict(entry.env_overrides)
    elif isinstance(policy, ModelSpec):
        return "model (its training observation)"
    else:
        observe, overrides = getattr(policy, "observe", None), dict(getattr(policy, "env_overrides", None) or {})
    observe = observe or env_kwargs.get("observe", "sensors")
    preview = overrides.get("preview_s", env_kwargs.get("preview_s", 0.0))
    return observe + (f" + {preview:g} s preview" if preview else "")


@dataclasses.dataclass(frozen=True)
class ModelSpec:
    """A trained model to evaluate, loaded in the worker (:func:`load_model_policy`) rather than pickled."""

    path: str
    options: tuple = ()  # (name, value) pairs for the model loader


def evaluate_pair(policy, name: str, env_id: str, env_kwargs: dict, scenario: str, seeds, curve=None,
                  in_worker: bool = True):
    """One (controller, scenario) pair of a benchmark, for a worker process.

    ``policy``: a baseline name, a :class:`ModelSpec` or a policy object. Returns
    (the metrics of each seed, the record of the first seed: the only one the
    time-response figure draws, which keeps what travels back small).
    ``in_worker``: one numba/torch thread (the workers already run in parallel).
    """
    if in_worker:
        _one_thread_per_worker()
    if isinstance(policy, str):
        policy = make_baseline(policy, env_id, env_kwargs)
    elif isinstance(policy, ModelSpec):
        policy = load_model_policy(policy.path, env_id, env_kwargs, **dict(policy.options))
    recs = rollout(policy, env_id, env_kwargs, scenario, seeds, name=name)
    return [episode_metrics(r, curve) for r in recs], recs[:1]


def _one_thread_per_worker():
    # the workers already run in parallel; numba's and torch's own thread pools would oversubscribe the CPUs
    # (the per-pod kernels are independent, so the thread count does not change the results)
    try:
        import numba

        numba.set_num_threads(1)
    except (ImportError, ValueError):  # pragma: no cover
        pass
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


def _evaluate_parallel(policies, env_id, env_kwargs, scenarios, seeds, curve, backend, address, max_workers, bar):
    """(metrics, records) of every (controller, scenario) pair, in the serial loop's order."""
    for name, pol in policies.items():
        if isinstance(pol, (str, ModelSpec)):
            continue
        try:
            if backend == "ray":
                import cloudpickle

                cloudpickle.dumps(pol)
            else:
                pickle.dumps(pol)
        except Exception as e:  # noqa: BLE001
            raise TypeError(f"policy {name!r} cannot be sent to a {backend} worker ({type(e).__name__}: {e}); "
                            "pass a baseline name, a ModelSpec or a picklable object, or use backend='serial'") from e
    pairs = [(name, sc) for name in policies for sc in scenarios]
    args = [(policies[name], name, env_id, env_kwargs, sc, seeds, curve) for name, sc in pairs]
    metrics, records = [], []
    for ms, recs in map_pairs(args, backend, address, max_workers, bar):
        metrics.extend(ms)
        records.extend(recs)
    return metrics, records


def map_pairs(args, backend, address=None, max_workers=None, bar=None) -> list:
    """:func:`evaluate_pair` over ``args`` (a list of its argument tuples) on ``backend``, results in order."""
    results = []
    if backend == "serial":
        for a in args:
            results.append(evaluate_pair(*a, in_worker=False))
            if bar is not None:
                bar.update(1)
        return results
    if backend == "ray":
        import ray

        started = not ray.is_initialized()
        if address:
            ray.init(address=address, ignore_reinit_error=True)
        else:
            ray.init(num_cpus=max_workers, include_dashboard=False, ignore_reinit_error=True)
        try:
            task = ray.remote(num_cpus=1)(evaluate_pair)
            refs = [task.remote(*a) for a in args]
            waiting = list(refs)
            while waiting:
                ready, waiting = ray.wait(waiting, num_returns=1)
                if bar is not None:
                    bar.update(len(ready))
            results = ray.get(refs)
        finally:
            if started:
                ray.shutdown()
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        workers = max_workers or os.cpu_count() or 1
        with ProcessPoolExecutor(max_workers=min(workers, len(args)),
                                 mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = [pool.submit(evaluate_pair, *a) for a in args]
            for _ in as_completed(futures):
                if bar is not None:
                    bar.update(1)
            results = [f.result() for f in futures]
    return results


def _write_report(d: Path, result, metrics, records, curve):
    from . import report

    rows = result["rows"]
    with open(d / "metrics.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (d / "metrics.json").write_text(json.dumps(_jsonable(result), indent=2))
    report.write_report(d, result, metrics, records, curve)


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
    try:
        spec = parse_seed_spec(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seeds must be N >= 1, A-B or A,B,C; got {text!r}") from None
    return spec if isinstance(spec, list) else list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + spec))


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {v}")
    return v


def check_env_kwargs(env_id: str, env_kwargs: dict) -> None:
    """Build the env once with ``env_kwargs``: its own TypeError/ValueError (unknown or bad argument) as a ValueError."""
    import gymnasium as gym

    try:
        gym.make(env_id, **env_kwargs).close()
    except (TypeError, ValueError) as e:
        raise ValueError(f"--env-kwargs: {e}") from None


def build_parser():
    p = argparse.ArgumentParser(prog="python -m hyperloop_env.benchmark", description=__doc__.split("\n\n")[0])
    p.add_argument("--controllers", default=",".join(DEFAULT_CONTROLLERS),
                   help="comma-separated controllers registered in hyperloop_env.plugins (the baselines: passive, "
                        "lead, lead_pd, skyhook, lqr (tuned), lqr_default, lqg, preview_lqr, mpc); '' for none")
    p.add_argument("--model", action="append", default=[], metavar="PATH.zip",
                   help="a trained SB3 model to include (repeatable; NAME=PATH names the row)")
    p.add_argument("--without-normalization", action="store_true",
                   help="the --model(s) were trained without VecNormalize: evaluate them although no "
                        "vecnormalize.pkl lies beside them (otherwise a missing file is an error)")
    p.add_argument("--suite", default=None, metavar="NAME|FILE.yaml",
                   help="run a suite of named conditions instead of --env/--env-kwargs/--scenarios/--seeds: "
                        "'standard' (hyperloop_env/suites/standard.yaml) or a YAML file of your own; writes "
                        "leaderboard.md/.json with normalised scores beside the per-condition report")
    p.add_argument("--conditions", default=None, help="with --suite: only these conditions (comma-separated)")
    p.add_argument("--seeds-per-condition", type=_positive_int, default=None,
                   help="with --suite: the first N of each condition's seeds (a quicker, less precise run)")
    p.add_argument("--bootstrap-reps", type=_positive_int, default=2000,
                   help="with --suite: stratified-bootstrap resamples of the aggregate CIs (default 2000)")
    p.add_argument("--env", default=None, help=f"env id (default {POD_ID})")
    p.add_argument("--env-kwargs", default=None, help="JSON dict of env arguments, e.g. '{\"actuators\": \"ideal\"}'")
    p.add_argument("--scenarios", default=None, help=f"comma-separated (default: all: {','.join(SCENARIOS)})")
    p.add_argument("--seeds", type=_parse_seeds, default=None,
                   help=f"N (N seeds from {EVAL_SEED_BASE}), A-B or A,B,C (default 5)")
    p.add_argument("--reference", default=None,
                   help="controller for paired differences: one of those evaluated, or 'none' (default: passive, "
                        "when it is evaluated)")
    p.add_argument("--out", default="benchmark_out",
                   help="output directory (metrics.json, metrics.csv, report.md, figures/). " + _OUT_HELP)
    p.add_argument("--overwrite", action="store_true",
                   help="replace the files a previous run listed in --out's manifest (never other files)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--backend", choices=BACKENDS, default="serial",
                   help="serial (in-process, default), local (process pool) or ray: spread the (controller, "
                        "scenario) pairs over workers")
    p.add_argument("--address", default=None, help="Ray cluster address (auto or HOST:PORT; default: a local "
                                                   "Ray instance)")
    p.add_argument("--workers", type=_positive_int, default=None,
                   help="local: pool size; ray without --address: CPUs of the local instance (default: all CPUs)")
    return p


def main(argv=None) -> int:
    import gymnasium as gym

    import hyperloop_env  # noqa: F401  (registers the ids)

    parser = build_parser()
    args = parser.parse_args(argv)
    if args.suite is not None:
        return _main_suite(parser, args)
    for flag, value in (("--conditions", args.conditions), ("--seeds-per-condition", args.seeds_per_condition)):
        if value is not None:
            parser.error(f"{flag} needs --suite")
    args.env = args.env or POD_ID
    args.env_kwargs = "{}" if args.env_kwargs is None else args.env_kwargs
    args.scenarios = ",".join(SCENARIOS) if args.scenarios is None else args.scenarios
    args.seeds = _parse_seeds("5") if args.seeds is None else args.seeds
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
    _check_backend_flags(parser, args)
    try:
        check_env_kwargs(args.env, env_kwargs)
    except ValueError as e:
        parser.error(str(e))
    model_opts = {"without_normalization": True} if args.without_normalization else {}
    policies: dict = {}
    for name in [c for c in args.controllers.split(",") if c]:
        try:
            plugins.controller_entry(name)
        except ValueError as e:
            parser.error(str(e))
        policies[name] = name
    for spec in args.model:
        name, _, path = spec.rpartition("=")
        name = name or Path(path).stem
        if name in policies:
            parser.error(f"two rows are named {name!r}: name the model with NAME=PATH")
        try:
            policies[name] = load_model_policy(path, args.env, env_kwargs, **model_opts)
        except (FileNotFoundError, ValueError, OSError) as e:
            parser.error(f"cannot load model {path!r}: {e}")
        if args.backend != "serial":
            # loaded (checked above) again in the worker
            policies[name] = ModelSpec(str(Path(path).resolve()), tuple(model_opts.items()))
    if not policies:
        parser.error("nothing to evaluate: give --controllers and/or --model")
    if args.reference is None:
        reference = "passive" if "passive" in policies else None
    else:
        reference = None if args.reference.lower() == "none" else args.reference
    if reference is not None and reference not in policies:
        parser.error(f"--reference {reference!r} is not among the controllers evaluated ({', '.join(policies)})")
    try:
        OutputDir(args.out, "benchmark", overwrite=args.overwrite).check()
        res = run_benchmark(policies, args.env, env_kwargs, scenarios, args.seeds, args.out,
                            reference=reference, progress=not args.no_progress, backend=args.backend,
                            address=args.address, max_workers=args.workers, overwrite=args.overwrite)
    except OutputDirError as e:
        print(f"benchmark: error: {e}", file=sys.stderr)
        return 2
    except ValueError as e:
        parser.error(str(e))
    print(f"benchmark: {len(res['rows'])} episodes in {res['meta']['elapsed_s']:.1f} s; "
          f"wrote {Path(args.out).resolve()}/report.md, metrics.json, metrics.csv")
    return 0


def _check_backend_flags(parser, args) -> None:
    """--address and --workers only with the backends that use them (the benchmark's and the suite's)."""
    if args.address and args.backend != "ray":
        parser.error("--address is a Ray cluster address: it needs --backend ray")
    if args.workers is not None and args.backend == "serial":
        parser.error("--workers sets the pool size of --backend local or ray; the serial backend has none")


def _main_suite(parser, args) -> int:
    """``--suite``: every controller and model in every condition; the leaderboard."""
    from . import suite as suite_mod

    for flag, value in (("--env", args.env), ("--env-kwargs", args.env_kwargs), ("--scenarios", args.scenarios),
                        ("--seeds", args.seeds), ("--reference", args.reference)):
        if value is not None:
            parser.error(f"{flag} cannot be combined with --suite: the suite file sets each condition's env, "
                         "scenario and seeds, and scores against its zero and references")
    _check_backend_flags(parser, args)
    try:
        s = suite_mod.load_suite(args.suite)
        if args.conditions:
            s = s.subset([c for c in args.conditions.split(",") if c])
        if args.seeds_per_condition:
            s = dataclasses.replace(s, conditions=tuple(dataclasses.replace(c, seeds=c.seeds[:args.seeds_per_condition])
                                                        for c in s.conditions))
        controllers = [c for c in args.controllers.split(",") if c]
        rows = suite_mod.check_controllers(s, controllers)  # with the suite's zero and references
    except (suite_mod.SuiteError, KeyError, ValueError) as e:
        parser.error(str(e).strip("'\""))
    models, facts = {}, {}
    model_opts = {"without_normalization": True} if args.without_normalization else {}
    for spec in args.model:
        name, _, path = spec.rpartition("=")
        name = name or Path(path).stem
        if name in models or name in rows:
            parser.error(f"two rows are named {name!r} (the suite evaluates {', '.join(rows)}): name the model "
                         "with NAME=PATH")
        try:
            facts[name] = suite_mod.inspect_model(s, path, model_opts)  # one load: it fits, and where it was trained
        except (FileNotFoundError, ValueError, OSError) as e:
            parser.error(f"cannot load model {path!r}: {e}")
        models[name] = path
    try:
        OutputDir(args.out, "suite", overwrite=args.overwrite).check()
        for name, path in models.items():
            bad = {c: r for c, r in facts[name][1].items() if r}
            if bad:
                first = next(iter(bad.values()))
                print(f"benchmark: warning: model {name} ({path}) is evaluated out of its training distribution in "
                      f"{len(bad)} of {len(s.conditions)} conditions (e.g. {'; '.join(first)}); the leaderboard "
                      "marks them", file=sys.stderr)
        board = suite_mod.run_suite(s, controllers, models, backend=args.backend, address=args.address,
                                    max_workers=args.workers, out_dir=args.out, overwrite=args.overwrite,
                                    progress=not args.no_progress, bootstrap_reps=args.bootstrap_reps,
                                    model_options=model_opts, model_facts=facts)
    except OutputDirError as e:
        print(f"benchmark: error: {e}", file=sys.stderr)
        return 2
    print("\n".join(board["finding"]))
    print(f"benchmark: suite {s.name}: {len(s.conditions)} conditions in {board['elapsed_s']:.0f} s; wrote "
          f"{Path(args.out).resolve()}/leaderboard.md, leaderboard.json, report.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
