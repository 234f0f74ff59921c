"""The one-off benchmark's engine: controllers x scenarios x seeds through the shared evaluator.

``python -m hyperloop_env.benchmark --controllers passive,lead,lead_pd,skyhook,lqr
[--model PATH.zip ...] --env ID --scenarios ... --seeds N --out DIR`` writes
DIR/metrics.json, DIR/metrics.csv (a row per controller x scenario x seed, units in
the column names) and DIR/report.md with figures. The directory is written whole or
not at all (built in a temporary sibling, then renamed into place).

``--backend local`` (a process pool) or ``--backend ray [--address auto|HOST:PORT]``
spreads the (controller, scenario) pairs over workers; each pair is the same
:func:`~hyperloop_env.metrics.evaluation.rollout` as in the default serial loop, and the
results are put back in the serial order, so metrics.json (but for ``elapsed_s``)
and the report are the same (see docs/distributed.md).

``--bound`` (:func:`clairvoyant_per_seed`) adds the clairvoyant controller of each evaluated episode, through
:func:`hyperloop_env.plugins.clairvoyant_function` (``baselines.clairvoyant`` registers it; this package does not
import it): metrics.json's ``meta["bound"]`` and report.md's "headroom to the bound".
"""

from __future__ import annotations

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

from hyperloop_env import POD_ID, plugins
from hyperloop_env.benchmark.report import bound_summary
from hyperloop_env.benchmark.writer import write_benchmark_files
from hyperloop_env.envs.core import SCENARIOS
from hyperloop_env.metrics.evaluation import EVAL_SEED_BASE, episode_metrics, parse_seed_spec, rollout, summarize
from hyperloop_env.utils.io import jsonable
from hyperloop_env.utils.outdir import OutputDir, OutputDirError

DEFAULT_CONTROLLERS = ("passive", "lead", "lead_pd", "skyhook", "lqr", "lqg", "preview_lqr", "mpc")
BACKENDS = ("serial", "local", "ray")


def progress_bar(total: int, enabled: bool):
    """A tqdm bar over ``total`` runs, or None when disabled (or tqdm is missing)."""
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
    kw = entry.env_kwargs_for(env_kwargs)
    overrides = dict(entry.env_overrides)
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


def run_record(model_path: str | os.PathLike) -> dict:
    """The training run's record of a model (``run.json``: ``algo``, ``env_id``, ``seed``, ...), or ``{}``.

    ``run.json`` lies in the run directory that agents/train writes: the model's folder, or the
    folder above ``checkpoints/`` for a checkpoint (``agents.policy.run_dir_of``, which this layer
    cannot import). A missing or unreadable file is ``{}``: the model is still evaluated, its
    training seed unknown.
    """
    p = Path(model_path).resolve()
    run_dir = p.parent.parent if p.parent.name == "checkpoints" else p.parent
    try:
        record = json.loads((run_dir / "run.json").read_text())
    except (OSError, ValueError):
        return {}
    return record if isinstance(record, dict) else {}


def run_benchmark(policies: dict, env_id: str = POD_ID, env_kwargs: dict | None = None, scenarios=("roughness",),
                  seeds=None, out_dir=None, reference: str | None = "passive", progress: bool = True,
                  curve=None, backend: str = "serial", address: str | None = None,
                  max_workers: int | None = None, overwrite: bool = False, extra_meta: dict | None = None,
                  analysis: bool = False, bound: bool = False, bound_seeds: int | None = None) -> dict:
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
    see :mod:`hyperloop_env.utils.outdir`; ``overwrite`` as there) or an
    :class:`~hyperloop_env.utils.outdir.OutputDir` the caller already holds (a training run's
    directory, where the report lands beside the model).

    ``extra_meta``: entries added to the report's meta, e.g. ``seeds_disjoint_from_training``
    from a caller that knows the training seeds (the report's seed sentence reads it).

    ``bound``: also the clairvoyant of each scenario's first ``bound_seeds`` seeds (all: None), in this process
    (:func:`clairvoyant_per_seed`; about a minute per 5 s episode at the default hardware, cached on disk), into
    ``meta["bound"]`` and report.md's "headroom to the bound".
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
    if bound_seeds is not None and (not isinstance(bound_seeds, int) or bound_seeds < 1):
        raise ValueError(f"bound_seeds must be an integer >= 1 or None, got {bound_seeds!r}")
    if bound:
        plugins.clairvoyant_function()  # ValueError now, before the work, when nothing registered one
    args = (policies, env_id, env_kwargs, scenarios, seeds)
    rest = (reference, progress, curve, backend, address, max_workers, dict(extra_meta or {}), analysis,
            (bound_seeds or 0) if bound else None)
    if out_dir is None or isinstance(out_dir, OutputDir):
        return _run_benchmark(*args, out_dir, *rest)
    with OutputDir(out_dir, "benchmark", overwrite=overwrite) as od:
        return _run_benchmark(*args, od, *rest)


def _run_benchmark(policies, env_id, env_kwargs, scenarios, seeds, out, reference, progress, curve, backend,
                   address, max_workers, extra_meta, analysis=False, bound_seeds=None) -> dict:
    env_kwargs = dict(env_kwargs or {})
    seeds = list(seeds if seeds is not None else range(EVAL_SEED_BASE, EVAL_SEED_BASE + 5))
    scenarios = list(scenarios)
    for sc in scenarios:
        if sc not in SCENARIOS:
            raise ValueError(f"unknown scenario {sc!r}; choose from {', '.join(SCENARIOS)}")
    ood = out_of_distribution(policies, env_id, env_kwargs, scenarios)  # before the work: a bad model fails here
    if backend != "serial":
        built = dict(policies)  # names and specs are built in the workers
        bar = progress_bar(len(built) * len(scenarios), progress)
        t0 = time.perf_counter()
        metrics, records = _evaluate_parallel(built, env_id, env_kwargs, scenarios, seeds, curve, backend, address,
                                              max_workers, bar)
    else:
        built = {}
        for name, pol in policies.items():
            built[name] = make_baseline(pol, env_id, env_kwargs) if isinstance(pol, str) else pol
        bar = progress_bar(len(built) * len(scenarios), progress)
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
    if bound_seeds is not None:  # 0: every seed
        t1 = time.perf_counter()
        meta["bound"] = {sc: bound_summary(clairvoyant_per_seed(env_id, env_kwargs, sc, seeds[:bound_seeds or None]),
                                           metrics, sc, list(built)) for sc in scenarios}
        meta["bound_elapsed_s"] = time.perf_counter() - t1
    result = {"meta": meta, "summary": summary, "rows": [m.row() for m in metrics]}
    if out is not None:
        extra = None
        if analysis:  # the frequency response of each row (hyperloop_env.analysis), into the same report
            from hyperloop_env.analysis import write_analysis

            pols = {name: load_model_policy(pol.path, env_id, env_kwargs, **dict(pol.options))
                    if isinstance(pol, ModelSpec) else pol for name, pol in built.items()}
            extra = lambda d: write_analysis(pols, env_id, env_kwargs, d).markdown  # noqa: E731
        out.stage(lambda d: write_benchmark_files(d, result, metrics, records, curve, analysis=extra))
    return result


def clairvoyant_per_seed(env_id: str, env_kwargs: dict, scenario: str, seeds) -> list[dict]:
    """The registered clairvoyant (:func:`hyperloop_env.plugins.clairvoyant_function`) of each seed's episode: a list
    of its dicts (``applies``, ``reason``, ``seed``, ``wk_rms_m_s2``, ...); it stops at the first episode it does
    not apply to (the env, not the seed, decides that)."""
    fn = plugins.clairvoyant_function()
    out = []
    for s in seeds:
        r = dict(fn(env_id, dict(env_kwargs or {}), scenario, int(s)))
        r.setdefault("seed", int(s))
        out.append(r)
        if not r.get("applies"):
            break
    return out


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
