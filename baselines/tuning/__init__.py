"""Tuning the ``lqr`` to its setting: a documented search over its options, cached per env configuration.

The benchmark's ``lqr`` (and the gain of ``lqg``) is :class:`~baselines.controllers.LQRController`
with options tuned by :func:`tune_lqr` for the env configuration it runs in; the
defaults stay reachable as ``lqr_default`` (:mod:`baselines.plugin`) and as
``make_controller("lqr", env)``.

The procedure (version :data:`TUNING_VERSION`)
----------------------------------------------
Objective: the mean ISO 2631-1 Wk-weighted r.m.s. body acceleration of the project's
evaluator (:func:`hyperloop_env.metrics.evaluation.rollout`, :func:`~hyperloop_env.metrics.evaluation.episode_metrics`)
over TRAINING seeds (default 0–9, all below ``EVAL_SEED_BASE``), one 5 s episode each
on ``roughness``, with the full-state ``lqr``. Constraint: no episode may end early,
and with a margin of :data:`SAFETY_MARGIN` (10 %) of each limit's distance from
equilibrium, the peak suspension travel stays below 0.9 × ``travel_limit_m`` and the
smallest air gap above ``min_gap_m`` + 0.1 (h0 − ``min_gap_m``): ten seeds do not see the
tail of the track distribution, so a design that merely survives them is refused.

1. The reference: the default options (their value is reported beside the result).
2. Structure: every combination of the discrete options, ``cost`` ∈ {integral, wk},
   ``damper`` ∈ {lqr, fixed} and (physical actuators, where the damper has a lag)
   ``damper_lag`` ∈ {False, True}, at the base weights of :data:`BASE_WEIGHTS` (and a
   fixed damper at √(c_min b_s), the geometric middle of the soft range).
3. Weights: a coordinate pattern search from the best feasible structure over the
   continuous options on a log scale (:data:`SEARCH_BOUNDS`): ``travel_weight``,
   ``gap_weight``, ``effort_weight``, and ``damper_weight`` (damper="lqr") or
   ``damper_coefficient_N_s_per_m`` (damper="fixed", within the damper's realisable
   [c_min, b_s] in physical mode). Each option in turn is multiplied and divided by
   the step (first ×3), and moved on in a direction while that improves the
   objective by more than :data:`MIN_IMPROVEMENT`; after a pass over all options
   without improvement the step is square-rooted (×√3, then ×3^¼) and the search
   stops after the last one, or when ``budget`` evaluations (rollouts over all the
   seeds, the reference and the structures included) are spent.

The normalising options are fixed so that the result depends only on what the cache
key holds: ``acc_ref_m_s2`` = 1, ``travel_limit_m`` and ``gap_scale_m`` from the env's
limits and geometry (reward weights do not enter: the objective is the Wk r.m.s.).

Cache
-----
Keyed by :func:`config_key`: a SHA-256 of (the env id, the configuration that
shapes the dynamics and the episode-end limits, :data:`TUNING_VERSION`), see
:func:`config_identity`; the episode length, the scenario, the observation mode, the
sensors and the reward weights are not part of it. Lookup order: the entries the
package ships (``baselines/data/lqr_tuned.json``: the default pod and quarter, with
physical and ideal actuators), then the user cache, ``$HYPERLOOP_ENV_CACHE_DIR``, else
``$XDG_CACHE_HOME/hyperloop_env``, else ``~/.cache/hyperloop_env`` (file
``lqr_tuned.json``), where :func:`tune_lqr` stores what it tunes.

With no entry for the configuration, the benchmark's ``lqr`` and ``lqg``
(:func:`tuned_lqr_options`) tune once, with the small budget :data:`AUTO_TUNE_BUDGET`
(about 10–30 s on one core), printing that they do, and store the result in the
user cache; ``HYPERLOOP_ENV_LQR_AUTOTUNE=0`` makes them use the defaults with a
warning instead. ``python -m baselines.tuning --env ID --env-kwargs JSON`` tunes a
configuration with the full budget beforehand.

Importing this module (``import baselines`` does) registers :func:`make_tuned_controller` as
what ``make_controller("lqr" | "lqg", env, tuned=True)`` builds
(:data:`baselines.controllers.TUNED_CONTROLLERS`).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import functools
import json
import math
import os
import sys
import time
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np

import hyperloop_env
from hyperloop_env.metrics.evaluation import EVAL_SEED_BASE, episode_metrics, parse_seed_spec, rollout

from ..base import env_spec
from ..controllers import make_controller, register_tuned
from ..lqr import lqr_options
from .cache import (  # noqa: F401 - the configuration key and the cache, re-exported here
    CACHE_DIR_ENV,
    CACHE_FILE,
    EPISODE_S,
    SET_BY_TUNING,
    TUNING_VERSION,
    CacheFileError,
    check_cache_file,
    config_identity,
    config_key,
    env_arguments,
    lookup,
    package_cache_path,
    plain,
    user_cache_path,
    write_entry,
)

__all__ = [
    "TUNING_VERSION",
    "DEFAULT_SEEDS",
    "DEFAULT_BUDGET",
    "AUTO_TUNE_BUDGET",
    "Trial",
    "TuningResult",
    "config_identity",
    "config_key",
    "env_arguments",
    "user_cache_path",
    "package_cache_path",
    "lookup",
    "evaluate_options",
    "tune_lqr",
    "tuned_lqr_options",
    "make_tuned_controller",
    "main",
]

#: training seeds of the objective (below hyperloop_env.metrics.evaluation.EVAL_SEED_BASE)
DEFAULT_SEEDS = tuple(range(10))
#: evaluations of the full procedure (the CLI's default)
DEFAULT_BUDGET = 80
#: evaluations when the benchmark meets a configuration without a cache entry
AUTO_TUNE_BUDGET = 30
#: the scenario of the objective (its episode length: EPISODE_S, from baselines.tuning.cache)
SCENARIO = "roughness"
#: the constraint's margin: a fraction of each limit's distance from equilibrium
SAFETY_MARGIN = 0.1
#: relative improvement the pattern search needs to accept a move
MIN_IMPROVEMENT = 2e-3
#: the pattern search's steps (factors on the options), coarse to fine
STEPS = (3.0, math.sqrt(3.0), 3.0**0.25)
#: weights at which the structures are compared (and the search starts)
BASE_WEIGHTS = dict(travel_weight=10.0, gap_weight=0.1, effort_weight=0.01, damper_weight=0.01)
#: log-scale bounds of the continuous options (the fixed damper's coefficient: see SEARCH_BOUNDS_DAMPER)
SEARCH_BOUNDS = dict(travel_weight=(0.1, 1e3), gap_weight=(1e-3, 1e2), effort_weight=(1e-4, 10.0),
                     damper_weight=(1e-4, 10.0))
#: environment variable that turns the benchmark's one-off tuning off ("0", "false", "no", "off")
AUTOTUNE_ENV = "HYPERLOOP_ENV_LQR_AUTOTUNE"


# ---------------------------------------------------------------------------
# The objective


@dataclasses.dataclass(frozen=True)
class Trial:
    """One evaluation of the objective: the options and what the evaluator measured over the seeds."""

    options: dict
    wk_rms_m_s2: float
    terminations: int
    max_travel_m: float
    min_gap_m: float
    feasible: bool

    @property
    def objective(self) -> float:
        """The mean Wk r.m.s., or inf when the constraint is violated."""
        return self.wk_rms_m_s2 if self.feasible else math.inf


@dataclasses.dataclass(frozen=True)
class TuningResult:
    """The tuned options of one configuration (a cache entry), and whether it came from the cache."""

    key: str
    env_id: str
    options: dict
    wk_rms_m_s2: float
    default_wk_rms_m_s2: float
    seeds: tuple
    budget: int
    evaluations: int
    elapsed_s: float
    cached: bool
    source: str
    identity: dict
    trials: tuple = ()

    def entry(self) -> dict:
        return {"env_id": self.env_id, "identity": self.identity, "procedure_version": TUNING_VERSION,
                "options": self.options, "objective_wk_rms_m_s2": self.wk_rms_m_s2,
                "default_wk_rms_m_s2": self.default_wk_rms_m_s2, "seeds": list(self.seeds), "budget": self.budget,
                "evaluations": self.evaluations, "elapsed_s": round(self.elapsed_s, 1), "scenario": SCENARIO,
                "episode_s": EPISODE_S,
                "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}

    @classmethod
    def from_entry(cls, key: str, entry: dict) -> "TuningResult":
        return cls(key=key, env_id=entry["env_id"], options=dict(entry["options"]),
                   wk_rms_m_s2=float(entry["objective_wk_rms_m_s2"]),
                   default_wk_rms_m_s2=float(entry["default_wk_rms_m_s2"]), seeds=tuple(entry["seeds"]),
                   budget=int(entry["budget"]), evaluations=int(entry["evaluations"]),
                   elapsed_s=float(entry.get("elapsed_s", 0.0)), cached=True, source=entry.get("source", ""),
                   identity=entry.get("identity", {}))


def _tuning_kwargs(env_kwargs: dict, control_dt_s: float) -> dict:
    kw = {k: v for k, v in dict(env_kwargs or {}).items() if k not in SET_BY_TUNING and k != "max_episode_steps"}
    kw["episode_s"] = EPISODE_S
    kw["max_episode_steps"] = int(round(EPISODE_S / control_dt_s))
    return kw


def evaluate_options(env_id: str, env_kwargs: dict, options: dict, seeds) -> Trial:
    """The objective and the constraint of the full-state ``lqr`` with ``options`` (see the module docstring)."""
    probe = gym.make(env_id, observe="state", **env_kwargs)
    try:
        try:
            ctrl = make_controller("lqr", probe, **options)
        except (ValueError, np.linalg.LinAlgError):  # the Riccati solver failed for these weights: no design
            return Trial(dict(options), math.inf, 0, math.nan, math.nan, False)
        core = probe.unwrapped.core
        h0 = (core.vehicle.corner_params if core.n_corners == 2 else core.quarter).equilibrium_gap_m
        t = core.task
    finally:
        probe.close()
    ms = [episode_metrics(r) for r in rollout(ctrl, env_id, env_kwargs, SCENARIO, seeds, name="lqr")]
    wk = float(np.mean([m.wk_rms_m_s2 for m in ms]))
    ended = sum(m.termination != "time_limit" for m in ms)
    travel = max(m.max_suspension_travel_m for m in ms)
    gap = min(m.min_air_gap_m for m in ms)
    feasible = (ended == 0 and math.isfinite(wk) and travel <= (1.0 - SAFETY_MARGIN) * t.travel_limit_m
                and gap >= t.min_gap_m + SAFETY_MARGIN * (h0 - t.min_gap_m))
    return Trial(dict(options), wk, int(ended), float(travel), float(gap), bool(feasible))


def _structures(physical: bool):
    for cost in ("integral", "wk"):
        for damper in ("lqr", "fixed"):
            for lag in ((False, True) if physical else (False,)):
                yield {"cost": cost, "damper": damper, "damper_lag": lag}


def _search(evaluate, canonical, default_options: dict, fixed: dict, physical: bool, damper_bounds, budget: int,
            log):
    """The procedure of the module docstring over ``evaluate(options) -> Trial``; returns (best, default, trials).

    ``canonical(options)`` gives all the options with the defaults filled in: one design, one evaluation.
    """
    trials: dict = {}

    def run(opts):
        k = json.dumps(plain(canonical(opts)), sort_keys=True)
        if k not in trials:
            if len(trials) >= budget:
                return None
            trials[k] = evaluate(opts)
            tr = trials[k]
            log(f"  [{len(trials):3d}/{budget}] Wk {tr.wk_rms_m_s2:.4f}{'' if tr.feasible else ' (infeasible)'}  "
                f"{_short(opts)}")
        return trials[k]

    reference = run(default_options)
    best = reference
    for struct in _structures(physical):
        opts = dict(fixed, **struct, **{k: v for k, v in BASE_WEIGHTS.items()
                                        if not (struct["damper"] == "fixed" and k == "damper_weight")})
        if struct["damper"] == "fixed":
            opts["damper_coefficient_N_s_per_m"] = float(math.sqrt(damper_bounds[0] * damper_bounds[1]))
        tr = run(opts)
        if tr is None:
            break
        if tr.objective < best.objective:
            best = tr
    if not math.isfinite(best.objective):
        return best, reference, list(trials.values())
    start = best.options
    names = ["travel_weight", "gap_weight", "effort_weight"]
    names.append("damper_coefficient_N_s_per_m" if start.get("damper") == "fixed" else "damper_weight")
    names = [n for n in names if isinstance(start.get(n), (int, float)) and start[n] > 0]
    bounds = dict(SEARCH_BOUNDS, damper_coefficient_N_s_per_m=damper_bounds)
    for step in STEPS:
        improved = True
        while improved:
            improved = False
            for name in names:
                for direction in (step, 1.0 / step):
                    moved = False
                    while True:
                        lo, hi = bounds[name]
                        value = float(min(max(best.options[name] * direction, lo), hi))
                        if value == best.options[name]:
                            break
                        tr = run(dict(best.options, **{name: value}))
                        if tr is None:
                            return best, reference, list(trials.values())
                        if tr.objective < best.objective * (1.0 - MIN_IMPROVEMENT):
                            best, moved, improved = tr, True, True
                        else:
                            break
                    if moved:
                        break
    return best, reference, list(trials.values())


def _short(opts: dict) -> str:
    keys = ("cost", "damper", "damper_lag", "travel_weight", "gap_weight", "effort_weight", "damper_weight",
            "damper_coefficient_N_s_per_m")
    return " ".join(f"{k}={opts[k]:.3g}" if isinstance(opts[k], float) else f"{k}={opts[k]}"
                    for k in keys if opts.get(k) is not None)


def tune_lqr(env_id: str | None = None, env_kwargs: dict | None = None, seeds=DEFAULT_SEEDS,
             budget: int = DEFAULT_BUDGET, *, cache: bool = True, refresh: bool = False,
             cache_dir: str | os.PathLike | None = None, verbose: bool = False,
             overwrite: bool = False) -> TuningResult:
    """Tune the ``lqr``'s options for one env configuration (the procedure of the module docstring).

    Parameters
    ----------
    env_id, env_kwargs
        The env and its arguments (default: ``hyperloop_env.POD_ID`` with its defaults).
        The observation mode, scenario and episode length are the tuning's own.
    seeds
        Training seeds of the objective, all below ``EVAL_SEED_BASE`` (default 0–9).
    budget
        The most evaluations (rollouts over all the seeds) the procedure may spend.
    cache, refresh, cache_dir
        With ``cache`` (default), an entry for the configuration tuned on the same seeds
        with at least this budget is returned as it is (``cached=True``), and a new result
        is stored in the user cache (or ``cache_dir``); ``refresh`` tunes again anyway.
    overwrite
        A file in the cache's place that this module did not write is moved aside and a new
        cache started there (without it, such a file is left alone and the result not cached,
        with a warning; see :func:`~baselines.tuning.cache.write_entry`).
    verbose
        Print each evaluation (to stderr).
    """
    env_id = env_id or hyperloop_env.POD_ID
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise ValueError("tune_lqr: give at least one seed")
    if any(s >= EVAL_SEED_BASE or s < 0 for s in seeds):
        raise ValueError(f"tune_lqr: the tuning seeds must be training seeds, in [0, {EVAL_SEED_BASE:,}) "
                         f"(evaluation seeds start at {EVAL_SEED_BASE:,}), got {list(seeds)}")
    if isinstance(budget, bool) or not isinstance(budget, (int, np.integer)) or budget < 1:
        raise ValueError(f"tune_lqr: budget must be an integer >= 1 (evaluations), got {budget!r}")
    probe = gym.make(env_id, observe="state", **{k: v for k, v in dict(env_kwargs or {}).items()
                                                 if k not in SET_BY_TUNING and k != "max_episode_steps"})
    try:
        identity = config_identity(probe, env_id)
        spec = env_spec(probe)
    finally:
        probe.close()
    key = config_key(identity)
    if cache and not refresh:
        entry = lookup(key, cache_dir)
        if entry is not None and tuple(entry.get("seeds", ())) == seeds and int(entry.get("budget", 0)) >= budget:
            return TuningResult.from_entry(key, entry)
    kw = _tuning_kwargs(env_kwargs or {}, spec.control_dt_s)
    t = spec.task
    q = spec.corner
    act = spec.actuators
    physical = act.mode == "physical"
    b_s = q.secondary_damping_N_s_per_m
    damper_bounds = (act.damper_min_N_s_per_m, b_s) if physical else (0.05 * b_s, 2.0 * b_s)
    # the normalising options: fixed by the limits and the geometry (in the key), not by the reward weights
    fixed = dict(acc_ref_m_s2=1.0, travel_limit_m=t.travel_limit_m, gap_scale_m=q.equilibrium_gap_m - t.min_gap_m)
    default_options = lqr_options(spec)

    def log(msg):
        if verbose:
            print(msg, file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    best, reference, trials = _search(lambda o: evaluate_options(env_id, kw, o, seeds),
                                      lambda o: lqr_options(spec, **o), default_options, fixed, physical,
                                      damper_bounds, int(budget), log)
    elapsed = time.perf_counter() - t0
    if not math.isfinite(best.objective):
        warnings.warn(f"tune_lqr: no feasible design for {env_id} (key {key}); keeping the default options",
                      stacklevel=2)
        best = reference
    options = {k: v for k, v in best.options.items() if v is not None or k == "damper_coefficient_N_s_per_m"}
    result = TuningResult(key=key, env_id=env_id, options=plain(options), wk_rms_m_s2=best.wk_rms_m_s2,
                          default_wk_rms_m_s2=reference.wk_rms_m_s2, seeds=seeds, budget=int(budget),
                          evaluations=len(trials), elapsed_s=elapsed, cached=False, source="tuned",
                          identity=identity, trials=tuple(trials))
    if cache:
        path = Path(cache_dir) / CACHE_FILE if cache_dir is not None else user_cache_path()
        try:
            write_entry(path, key, result.entry(), overwrite=overwrite)
            result = dataclasses.replace(result, source=str(path))
        except CacheFileError as e:
            warnings.warn(f"tune_lqr: {e}; the result is not cached", stacklevel=2)
        except OSError as e:
            warnings.warn(f"tune_lqr: could not write the cache {path} ({e}); the result is not cached", stacklevel=2)
    return result


# ---------------------------------------------------------------------------
# What the benchmark uses


def _autotune_enabled() -> bool:
    return os.environ.get(AUTOTUNE_ENV, "1").strip().lower() not in ("0", "false", "no", "off")


def tuned_lqr_options(env, auto_tune: bool | None = None, budget: int = AUTO_TUNE_BUDGET,
                      undelayed: bool = False) -> dict:
    """The tuned ``lqr`` options for ``env``'s configuration (cache lookup, else a one-off tuning).

    On a miss: with ``auto_tune`` (default: unless ``HYPERLOOP_ENV_LQR_AUTOTUNE=0``) the
    configuration is tuned once with ``budget`` evaluations, printing that it does (to
    stderr), and the result is cached; otherwise the default options are returned with
    a warning. ``undelayed``: the options of the same configuration without the sensor
    delay (``lqg``'s gain: its filter predicts the current state through the delay).
    """
    identity = config_identity(env, sensor_delay_steps=0 if undelayed else None)
    key = config_key(identity)
    entry = lookup(key)
    if entry is not None:
        return dict(entry["options"])
    auto_tune = _autotune_enabled() if auto_tune is None else auto_tune
    if not auto_tune:
        warnings.warn(f"baselines.tuning: no tuned lqr options cached for this configuration (key {key}) and "
                      f"{AUTOTUNE_ENV}=0: using the default options; tune it with python -m baselines.tuning",
                      stacklevel=2)
        return {}
    env_id, kw = env_arguments(env)
    if undelayed:
        kw["sensor_delay_steps"] = 0
    print(f"baselines.tuning: no tuned lqr options for this configuration of {env_id} (key {key}); tuning once on "
          f"training seeds {DEFAULT_SEEDS[0]}-{DEFAULT_SEEDS[-1]} with a budget of {budget} evaluations, cached in "
          f"{user_cache_path()} (set {AUTOTUNE_ENV}=0 to use the defaults instead)", file=sys.stderr, flush=True)
    res = tune_lqr(env_id, kw, DEFAULT_SEEDS, budget)
    if res.key != key:  # pragma: no cover - the rebuilt env must have the same identity
        warnings.warn(f"baselines.tuning: the rebuilt configuration has key {res.key}, not {key}", stacklevel=2)
    print(f"baselines.tuning: done in {res.elapsed_s:.0f} s: Wk {res.wk_rms_m_s2:.3f} m/s² on the training seeds "
          f"(defaults {res.default_wk_rms_m_s2:.3f})", file=sys.stderr, flush=True)
    return dict(res.options)


def make_tuned_controller(name: str, env, **options):
    """``lqr`` with the tuned options for ``env`` (``options`` override them), or ``lqg`` on its gain."""
    if name == "lqr":
        return make_controller("lqr", env, **dict(tuned_lqr_options(env), **options))
    if name == "lqg":
        if "lqr_options" not in options:
            options = dict(options, lqr_options=tuned_lqr_options(env, undelayed=True))
        return make_controller("lqg", env, **options)
    raise ValueError(f"only lqr and lqg are tuned, not {name!r}")


# what make_controller(name, env, tuned=True) builds (baselines.controllers.TUNED_CONTROLLERS)
register_tuned("lqr", functools.partial(make_tuned_controller, "lqr"))
register_tuned("lqg", functools.partial(make_tuned_controller, "lqg"))


# ---------------------------------------------------------------------------
# CLI


#: ceilings of the CLI's counts (documented in its --help)
MAX_TUNING_SEEDS = 1000
MAX_BUDGET = 100_000


def _bounded_int(flag: str, limit: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer in [1, {limit:,}], got {text!r}") from None
        if not 1 <= v <= limit:
            raise argparse.ArgumentTypeError(f"{flag} {text} is outside [1, {limit:,}]")
        return v
    return parse


def parse_tuning_seeds(text: str) -> list[int]:
    """``--seeds``: A-B, A,B,C or N (the training seeds 0..N-1); training seeds only, at most MAX_TUNING_SEEDS."""
    text = text.strip()
    try:
        spec = parse_seed_spec(text, max_seeds=MAX_TUNING_SEEDS)
    except ValueError as e:
        why = str(e)
        if "more than" in why:
            raise argparse.ArgumentTypeError(why) from None
        raise argparse.ArgumentTypeError(f"must be N (the training seeds 0..N-1, N >= 1), A-B or A,B,C, got "
                                         f"{text!r}") from None
    if isinstance(spec, int):
        if spec >= EVAL_SEED_BASE:
            raise argparse.ArgumentTypeError(
                f"--seeds {text} is read as a count of seeds (the training seeds 0-{spec - 1}); seed {spec} "
                f"itself is an evaluation seed (>= {EVAL_SEED_BASE:,}), which the tuning never uses")
        if spec > MAX_TUNING_SEEDS:
            raise argparse.ArgumentTypeError(f"--seeds {text}: {spec:,} seeds is more than the limit of "
                                             f"{MAX_TUNING_SEEDS:,}")
        return list(range(spec))
    bad = [x for x in spec if x < 0 or x >= EVAL_SEED_BASE]
    if bad:
        raise argparse.ArgumentTypeError(f"--seeds {text}: the tuning seeds must be training seeds, in "
                                         f"[0, {EVAL_SEED_BASE:,}); got {bad[:5]}")
    return spec


def build_parser():
    p = argparse.ArgumentParser(prog="python -m baselines.tuning", description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default=None, help="env id (default: hyperloop_env.POD_ID)")
    p.add_argument("--env-kwargs", default="{}", help="JSON dict of env arguments, e.g. '{\"actuators\": \"ideal\"}'")
    p.add_argument("--seeds", type=parse_tuning_seeds, default=f"{DEFAULT_SEEDS[0]}-{DEFAULT_SEEDS[-1]}",
                   help=f"training seeds: A-B or A,B,C (below {EVAL_SEED_BASE:,}), or N for 0..N-1; at most "
                        f"{MAX_TUNING_SEEDS:,} seeds")
    p.add_argument("--budget", type=_bounded_int("--budget", MAX_BUDGET), default=DEFAULT_BUDGET,
                   help=f"evaluations (rollouts over all the seeds), 1 to {MAX_BUDGET:,}")
    p.add_argument("--refresh", action="store_true", help="tune again even if the cache has an entry")
    p.add_argument("--cache-dir", default=None, help="cache directory (default: the user cache)")
    p.add_argument("--overwrite", action="store_true",
                   help=f"a {CACHE_FILE} there that this tool did not write is moved aside (renamed, never deleted) "
                        "and a new cache started; without it such a file is refused before any work")
    p.add_argument("--package-data", action="store_true",
                   help="store the entry in the package's baselines/data/lqr_tuned.json (for the maintainers)")
    p.add_argument("--quiet", action="store_true", help="do not print each evaluation")
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        env_kwargs = json.loads(args.env_kwargs)
        if not isinstance(env_kwargs, dict):
            raise ValueError
    except ValueError:
        parser.error(f"--env-kwargs must be a JSON object, got {args.env_kwargs!r}")
    seeds = args.seeds
    if args.env is not None and args.env not in gym.registry:
        ids = sorted(k for k in gym.registry if k.startswith("hyperloop_env/"))
        parser.error(f"unknown env id {args.env!r}; registered: {', '.join(ids)}")
    target = (package_cache_path() if args.package_data else
              Path(args.cache_dir) / CACHE_FILE if args.cache_dir is not None else user_cache_path())
    try:
        check_cache_file(target, args.overwrite)  # before the work
    except CacheFileError as e:
        print(f"baselines.tuning: error: {e} (nothing was tuned or written)", file=sys.stderr)
        return 2
    try:
        res = tune_lqr(args.env, env_kwargs, seeds, args.budget, refresh=args.refresh or args.package_data,
                       cache_dir=args.cache_dir, verbose=not args.quiet, cache=not args.package_data,
                       overwrite=args.overwrite)
    except (TypeError, ValueError) as e:
        print(f"baselines.tuning: error: {e}", file=sys.stderr)
        return 2
    if args.package_data:
        write_entry(package_cache_path(), res.key, res.entry(), overwrite=args.overwrite)
        where = str(package_cache_path())
    else:
        where = res.source
    print(json.dumps({"key": res.key, "env_id": res.env_id, "cached": res.cached, "stored": where,
                      "options": res.options, "objective_wk_rms_m_s2": res.wk_rms_m_s2,
                      "default_wk_rms_m_s2": res.default_wk_rms_m_s2, "evaluations": res.evaluations,
                      "elapsed_s": round(res.elapsed_s, 1)}, indent=1))
    return 0

