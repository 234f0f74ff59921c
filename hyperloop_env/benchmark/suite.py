"""Test suites: named conditions (env arguments, scenario, held-out seeds) from one YAML file.

``python -m hyperloop_env.benchmark --suite standard [--model PATH.zip ...] [--backend local]``
evaluates every controller (and model) in every condition of the suite, scores each
episode against the suite's zero (passive) and its references (:mod:`hyperloop_env.metrics.scores`)
and writes a leaderboard (:mod:`hyperloop_env.benchmark.leaderboard`): ``leaderboard.md``,
``leaderboard.json``, ``metrics.csv`` and figures, beside a per-condition ``report.md``.

The file (``hyperloop_env/benchmark/suites/standard.yaml`` is the model for one)::

    name: standard
    env_id: hyperloop_env/HyperloopPod-v1
    zero: passive                        # score 0
    references: [lqr, lqg, preview_lqr, mpc]   # score 1: the best of them in each condition
    seeds_per_condition: 5
    seed_base: 3000000                   # condition k: seed_base + seed_stride k + (0 .. n-1)
    seed_stride: 1000
    conditions:
      - name: nominal
      - name: speed_250
        env: {speed_m_s: 250.0}          # env arguments over the env's defaults
      - name: braking
        speed_ramp: {start_m_s: 150.0, rate_m_s2: -max}
      - name: step_1mm
        scenario: step_1mm
        seeds: [3900000, 3900001, 3900002, 3900003, 3900004]   # explicit seeds (as many as the others)

**Training runs.** ``models`` maps a row to one model file or to a list of them, the training runs
of one method (the CLI's ``--model NAME=PATH`` repeated, or ``NAME=GLOB``). Each run is evaluated
on every condition under the label ``NAME#k`` (k: its index in the list) and the row aggregates
them as rliable does (:func:`hyperloop_env.metrics.scores.aggregate_runs`): IQM, mean, median and
optimality gap with CIs over runs, each run's own scores, the probability of improvement over
every other row and performance profiles over runs. One model stays a single run (its row and
label ``NAME``, its CIs over episodes, as before); so is a classical controller, deterministic
given the seed. The runs of one row must be different files trained on the same env id, in the
same observation mode, by the same algorithm (:func:`check_runs`); each run's record
(``run.json``) gives its training seed.

Everything is checked before any work: unknown keys, types, duplicate names or seeds,
the same number of seeds in every condition (the stratified bootstrap resamples seeds
within each condition), and every condition's env is built once (its own error, naming
the condition). Seeds below 2,000,000 are accepted (a user's suite), but the project trains
below 1,000,000 and evaluates during training from 1,000,000: such seeds are not held out.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
from pathlib import Path

from hyperloop_env import POD_ID, plugins
from hyperloop_env.benchmark import leaderboard
from hyperloop_env.benchmark.engine import (
    BACKENDS,
    ModelSpec,
    clairvoyant_per_seed,
    load_model_policy,
    map_pairs,
    observation_label,
    progress_bar,
    run_record,
)
from hyperloop_env.benchmark.report import bound_summary
from hyperloop_env.metrics import scores
from hyperloop_env.utils.outdir import OutputDir

__all__ = ["Condition", "Suite", "SuiteError", "load_suite", "suite_names", "SUITES_DIR", "ModelRun", "inspect_run",
           "inspect_model", "check_runs", "run_label", "run_suite", "RUN_SEPARATOR"]

#: the suites shipped with the package (``--suite NAME``)
SUITES_DIR = Path(__file__).with_name("suites")

_TOP_KEYS = {"name", "version", "description", "env_id", "zero", "references", "seeds_per_condition", "seed_base",
             "seed_stride", "conditions"}
_CONDITION_KEYS = {"name", "description", "env", "scenario", "seeds", "speed_ramp"}
_RAMP_KEYS = {"start_m_s", "rate_m_s2"}
#: the largest seed count a condition may have (a native vector env of that many pods per rollout)
MAX_SEEDS_PER_CONDITION = 1024


class SuiteError(ValueError):
    """A suite file that cannot be run; the message names the file and the key."""


@dataclasses.dataclass(frozen=True)
class Condition:
    """One named condition: env arguments (scenario included) and its seeds."""

    name: str
    env_kwargs: dict
    seeds: tuple[int, ...]
    description: str = ""

    @property
    def scenario(self) -> str:
        return self.env_kwargs.get("scenario", "roughness")

    def rollout_kwargs(self) -> dict:
        """The env arguments without the scenario (which the evaluator passes on its own)."""
        return {k: v for k, v in self.env_kwargs.items() if k != "scenario"}


@dataclasses.dataclass(frozen=True)
class Suite:
    name: str
    env_id: str
    zero: str
    references: tuple[str, ...]
    conditions: tuple[Condition, ...]
    source: str = ""
    description: str = ""
    version: int = 1

    def condition(self, name: str) -> Condition:
        for c in self.conditions:
            if c.name == name:
                return c
        raise KeyError(f"suite {self.name!r} has no condition {name!r}; it has: "
                       f"{', '.join(c.name for c in self.conditions)}")

    def subset(self, names) -> "Suite":
        """The suite restricted to the named conditions (in the file's order)."""
        names = list(names)
        for n in names:
            self.condition(n)
        return dataclasses.replace(self, conditions=tuple(c for c in self.conditions if c.name in names))

    def all_seeds(self) -> set[int]:
        return {s for c in self.conditions for s in c.seeds}


def suite_names() -> list[str]:
    """Names of the suites shipped with the package."""
    return sorted(p.stem for p in SUITES_DIR.glob("*.yaml"))


def _path_of(name_or_path: str | os.PathLike) -> Path:
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists() or os.sep in str(name_or_path):
        if not p.is_file():
            raise SuiteError(f"suite file not found: {p}")
        return p
    shipped = SUITES_DIR / f"{name_or_path}.yaml"
    if not shipped.is_file():
        raise SuiteError(f"unknown suite {str(name_or_path)!r}: shipped suites are {', '.join(suite_names())}; "
                         "or pass the path of a .yaml file")
    return shipped


def _int(value, where: str, lo: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise SuiteError(f"{where}: expected an integer, got {value!r}")
    if lo is not None and value < lo:
        raise SuiteError(f"{where}: must be >= {lo}, got {value}")
    return value


def _ramp_profile(ramp, where: str, env_id: str, env_kwargs: dict):
    """``speed_ramp: {start_m_s, rate_m_s2}`` as the env's piecewise-linear speed profile."""
    import gymnasium as gym

    if not isinstance(ramp, dict):
        raise SuiteError(f"{where}: expected a mapping with start_m_s and rate_m_s2, got {ramp!r}")
    unknown = set(ramp) - _RAMP_KEYS
    missing = _RAMP_KEYS - set(ramp)
    if unknown or missing:
        raise SuiteError(f"{where}: keys must be exactly start_m_s and rate_m_s2 (unknown: {sorted(unknown)}, "
                         f"missing: {sorted(missing)})")
    start, rate = ramp["start_m_s"], ramp["rate_m_s2"]
    if isinstance(start, bool) or not isinstance(start, (int, float)) or not math.isfinite(start) or start <= 0:
        raise SuiteError(f"{where}.start_m_s: expected a speed > 0 [m/s], got {start!r}")
    probe_kw = {k: v for k, v in env_kwargs.items() if k != "speed_profile"}
    try:
        env = gym.make(env_id, **probe_kw)
    except (TypeError, ValueError) as e:
        raise SuiteError(f"{where}: the condition's env does not build: {e}") from None
    try:
        core = env.unwrapped.core
        a_max = float(core.max_acceleration_m_s2)
        episode_s = float(core.episode_s)
    finally:
        env.close()
    if isinstance(rate, str):
        if rate.strip() not in ("max", "-max", "+max"):
            raise SuiteError(f"{where}.rate_m_s2: a number [m/s²], 'max' or '-max', got {rate!r}")
        # a hair inside the limit: the profile's slope is computed from its end points in floating point
        rate = (-1.0 if rate.strip().startswith("-") else 1.0) * a_max * (1.0 - 1e-9)
    elif isinstance(rate, bool) or not isinstance(rate, (int, float)) or not math.isfinite(rate):
        raise SuiteError(f"{where}.rate_m_s2: a number [m/s²], 'max' or '-max', got {rate!r}")
    end = float(start) + float(rate) * episode_s
    if end <= 0:
        raise SuiteError(f"{where}: the pod would stop within the episode ({start} m/s at {rate} m/s² for "
                         f"{episode_s} s)")
    return [[0.0, episode_s], [float(start), end]]


def _condition(raw, k: int, top: dict, where: str, env_id: str, taken_names: set) -> Condition:
    cw = f"{where}: conditions[{k}]"
    if not isinstance(raw, dict):
        raise SuiteError(f"{cw}: expected a mapping with at least a name, got {raw!r}")
    unknown = set(raw) - _CONDITION_KEYS
    if unknown:
        raise SuiteError(f"{cw}: unknown key(s) {sorted(unknown)}; accepted: {sorted(_CONDITION_KEYS)}")
    name = raw.get("name")
    if not isinstance(name, str) or not name.strip() or any(ch in name for ch in "/\\ \t\n|"):
        raise SuiteError(f"{cw}.name: a non-empty name without spaces, slashes or '|', got {name!r}")
    if name in taken_names:
        raise SuiteError(f"{cw}.name: {name!r} is used twice")
    taken_names.add(name)
    cw = f"{where}: condition {name!r}"
    env = raw.get("env", {})
    if env is None:
        env = {}
    if not isinstance(env, dict):
        raise SuiteError(f"{cw}.env: expected a mapping of env arguments, got {env!r}")
    env = dict(env)
    for bad in ("render_mode", "max_episode_steps"):
        if bad in env:
            raise SuiteError(f"{cw}.env: {bad} cannot be set by a suite")
    if "scenario" in raw:
        if "scenario" in env and env["scenario"] != raw["scenario"]:
            raise SuiteError(f"{cw}: scenario given twice ({raw['scenario']!r} and env.scenario {env['scenario']!r})")
        env["scenario"] = raw["scenario"]
    if "speed_ramp" in raw:
        if "speed_profile" in env:
            raise SuiteError(f"{cw}: give speed_ramp or env.speed_profile, not both")
        env["speed_profile"] = _ramp_profile(raw["speed_ramp"], f"{cw}.speed_ramp", env_id, env)
    if "seeds" in raw:
        seeds = raw["seeds"]
        if not isinstance(seeds, list) or not seeds:
            raise SuiteError(f"{cw}.seeds: expected a non-empty list of integers, got {seeds!r}")
        seeds = [_int(s, f"{cw}.seeds", 0) for s in seeds]
    else:
        n = top["seeds_per_condition"]
        seeds = [top["seed_base"] + top["seed_stride"] * k + i for i in range(n)]
    if len(set(seeds)) != len(seeds):
        raise SuiteError(f"{cw}.seeds: a seed is repeated")
    if len(seeds) > MAX_SEEDS_PER_CONDITION:
        raise SuiteError(f"{cw}.seeds: at most {MAX_SEEDS_PER_CONDITION} seeds per condition, got {len(seeds)}")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise SuiteError(f"{cw}.description: expected text, got {description!r}")
    return Condition(name=name, env_kwargs=env, seeds=tuple(seeds), description=description)


def load_suite(name_or_path: str | os.PathLike, check_envs: bool = True) -> Suite:
    """A shipped suite by name (``"standard"``) or a YAML file by path; :class:`SuiteError` on a bad file.

    ``check_envs``: build every condition's env once (its arguments' own errors, with the
    condition named). The controllers named as zero and references are checked by the caller
    (they live in :mod:`hyperloop_env.plugins`).
    """
    import yaml

    path = _path_of(name_or_path)
    where = str(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError) as e:
        raise SuiteError(f"{where}: cannot read: {e}") from None
    except yaml.YAMLError as e:
        raise SuiteError(f"{where}: not valid YAML: {e}") from None
    if not isinstance(data, dict):
        raise SuiteError(f"{where}: expected a mapping at the top (name, conditions, ...), got {type(data).__name__}")
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise SuiteError(f"{where}: unknown key(s) {sorted(unknown)}; accepted: {sorted(_TOP_KEYS)}")
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise SuiteError(f"{where}: name: expected text, got {name!r}")
    env_id = data.get("env_id", POD_ID)
    import gymnasium as gym

    import hyperloop_env  # noqa: F401  (registers the ids)

    if not isinstance(env_id, str) or env_id not in gym.registry:
        raise SuiteError(f"{where}: env_id {env_id!r} is not registered")
    zero = data.get("zero", "passive")
    refs = data.get("references", ["lqr", "lqg", "preview_lqr", "mpc"])
    if not isinstance(zero, str) or not zero:
        raise SuiteError(f"{where}: zero: expected a controller name, got {zero!r}")
    if isinstance(refs, str) or not isinstance(refs, list) or not refs or not all(isinstance(r, str) for r in refs):
        raise SuiteError(f"{where}: references: expected a non-empty list of controller names, got {refs!r}")
    if zero in refs:
        raise SuiteError(f"{where}: the zero controller {zero!r} cannot also be a reference")
    top = {"seeds_per_condition": _int(data.get("seeds_per_condition", 5), f"{where}: seeds_per_condition", 1),
           "seed_base": _int(data.get("seed_base", 3_000_000), f"{where}: seed_base", 0),
           "seed_stride": _int(data.get("seed_stride", 1000), f"{where}: seed_stride", 1)}
    if top["seeds_per_condition"] > MAX_SEEDS_PER_CONDITION:
        raise SuiteError(f"{where}: seeds_per_condition: at most {MAX_SEEDS_PER_CONDITION}")
    raw_conditions = data.get("conditions")
    if not isinstance(raw_conditions, list) or not raw_conditions:
        raise SuiteError(f"{where}: conditions: expected a non-empty list")
    taken: set = set()
    conditions = [_condition(raw, k, top, where, env_id, taken) for k, raw in enumerate(raw_conditions)]
    counts = {len(c.seeds) for c in conditions}
    if len(counts) != 1:
        detail = ", ".join(f"{c.name}: {len(c.seeds)}" for c in conditions)
        raise SuiteError(f"{where}: every condition needs the same number of seeds (the stratified bootstrap "
                         f"resamples seeds within each condition); got {detail}")
    seen: dict[int, str] = {}
    for c in conditions:
        for s in c.seeds:
            if s in seen:
                raise SuiteError(f"{where}: seed {s} is used by conditions {seen[s]!r} and {c.name!r}; each "
                                 "condition needs its own seeds")
            seen[s] = c.name
    if check_envs:
        for c in conditions:
            try:
                gym.make(env_id, **c.env_kwargs).close()
            except (TypeError, ValueError) as e:
                raise SuiteError(f"{where}: condition {c.name!r}: its env arguments do not fit {env_id}: {e}") from None
    version = data.get("version", 1)
    description = data.get("description", "")
    if isinstance(version, bool) or not isinstance(version, int):
        raise SuiteError(f"{where}: version: expected an integer, got {version!r}")
    if not isinstance(description, str):
        raise SuiteError(f"{where}: description: expected text, got {description!r}")
    return Suite(name=name, env_id=env_id, zero=zero, references=tuple(refs), conditions=tuple(conditions),
                 source=where, description=description, version=version)


# --------------------------------------------------------------------------- running a suite


def check_controllers(suite: Suite, names) -> list[str]:
    """The controllers to evaluate: ``names`` plus the suite's zero and references (which the scores need)."""
    from hyperloop_env import plugins

    out = list(dict.fromkeys([suite.zero, *suite.references, *names]))
    for n in out:
        plugins.controller_entry(n)  # ValueError naming the registered ones
    return out


#: between a row's name and a run's index in the label of that run's episodes (``sac#3``); not allowed in a NAME
RUN_SEPARATOR = "#"


def run_label(row: str, k: int, n_runs: int) -> str:
    """The controller label of run ``k`` of ``n_runs`` of ``row`` in the metrics: ``row`` itself for one run."""
    return row if n_runs == 1 else f"{row}{RUN_SEPARATOR}{k}"


@dataclasses.dataclass(frozen=True)
class ModelRun:
    """One training run of a method: its model file and what its loader and its run record say of it."""

    path: str
    observes: str  # what it observes ("sensors", "state + 0.5 s preview")
    out_of_distribution: dict  # {condition: [reasons]} ([] inside its training distribution)
    env_id: str | None = None  # the env id it was trained on (run.json, else its training distribution record)
    algo: str | None = None  # run.json's "algo"
    training_seed: int | None = None  # run.json's "seed"
    num_timesteps: int | None = None  # run.json's "num_timesteps"

    def record(self) -> dict:
        return dataclasses.asdict(self)


def inspect_run(suite: Suite, model_path: str, options: dict | None = None) -> ModelRun:
    """What one load of the model (and its run record) says: observation, out-of-distribution reasons, training facts.

    The reasons depend only on the model's training record and each condition's arguments
    (its loader's ``out_of_distribution``; empty lists if it has none), so one load serves all
    conditions. Raises the loader's FileNotFoundError / ValueError for a model that cannot be used.
    """
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the caller summarises the reasons once per model
        policy = load_model_policy(model_path, suite.env_id, suite.conditions[0].rollout_kwargs(),
                                   **dict(options or {}))
    check = getattr(policy, "out_of_distribution", None)
    reasons = {c.name: list(check(suite.env_id, dict(c.env_kwargs))) if callable(check) else []
               for c in suite.conditions}
    rec = run_record(model_path)
    trained = dict(getattr(policy, "training_distribution", None) or {})
    env_id = rec.get("env_id") or trained.get("retired_env_id") or trained.get("env_id")

    def _int_or_none(v):
        return v if isinstance(v, int) and not isinstance(v, bool) else None

    return ModelRun(path=str(model_path), observes=observation_label(policy, {}), out_of_distribution=reasons,
                    env_id=env_id if isinstance(env_id, str) else None,
                    algo=rec.get("algo") if isinstance(rec.get("algo"), str) else None,
                    training_seed=_int_or_none(rec.get("seed")), num_timesteps=_int_or_none(rec.get("num_timesteps")))


def inspect_model(suite: Suite, model_path: str, options: dict | None = None) -> tuple[str, dict]:
    """(what the model observes, ``{condition: [out-of-distribution reasons]}``): :func:`inspect_run`'s first two."""
    r = inspect_run(suite, model_path, options)
    return r.observes, r.out_of_distribution


def _digest(path) -> str:
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check_runs(row: str, runs) -> None:
    """ValueError, naming the two runs, unless the :class:`ModelRun` s of ``row`` can be runs of one method.

    Refused: a NAME holding :data:`RUN_SEPARATOR`; two paths to the same file, or two files with the same
    bytes (a copy is not another training run: it would shrink the spread between runs); runs trained on
    different env ids, in different observation modes or by different algorithms (where both records say).
    """
    runs = list(runs)
    if RUN_SEPARATOR in row:
        raise ValueError(f"model name {row!r}: {RUN_SEPARATOR!r} is reserved for run labels (NAME{RUN_SEPARATOR}k)")
    if not runs:
        raise ValueError(f"model {row!r}: no model files")
    digests = {}
    for k, r in enumerate(runs):
        for q in runs[:k]:
            if os.path.samefile(r.path, q.path):
                raise ValueError(f"model {row!r}: {q.path} and {r.path} are the same file; each run is its own "
                                 "training run")
        d = _digest(r.path)
        if d in digests:
            raise ValueError(f"model {row!r}: {digests[d]} and {r.path} are the same model (identical bytes): a "
                             "copy is not another training run")
        digests[d] = r.path
    first = runs[0]
    for r in runs[1:]:
        for what, on, a, b in (("on different env ids", "on", first.env_id, r.env_id),
                               ("in different observation modes", "in", first.observes, r.observes),
                               ("by different algorithms", "by", first.algo, r.algo)):
            if a is not None and b is not None and a != b:
                raise ValueError(f"model {row!r}: its runs were trained {what}: {first.path} {on} {a!r}, {r.path} "
                                 f"{on} {b!r}; the runs of one NAME are one method (give each its own NAME)")


def _runs_of(models: dict) -> dict[str, list[str]]:
    """``{row: [path, ...]}`` from ``{row: path or [paths]}``."""
    out = {}
    for row, paths in models.items():
        if isinstance(paths, (str, os.PathLike)):
            paths = [paths]
        out[row] = [str(p) for p in paths]
        if not out[row]:
            raise ValueError(f"model {row!r}: no model files")
    return out


def run_suite(suite: Suite, controllers, models: dict | None = None, backend: str = "serial",
              address: str | None = None, max_workers: int | None = None, out_dir=None, overwrite: bool = False,
              progress: bool = True, bootstrap_reps: int = 2000, model_options: dict | None = None,
              model_facts: dict | None = None, bound: bool = False, bound_seeds: int | None = None) -> dict:
    """Every controller and model in every condition of ``suite``; scores, aggregates and the leaderboard.

    ``controllers``: baseline names (the suite's zero and references are added).
    ``models``: ``{row name: path of a model zip, or a list of them}``; a list is the training runs of
    one method (see the module's docstring), checked by :func:`check_runs`. Each model is loaded per
    condition with that condition's env arguments (in the worker on the parallel backends);
    ``model_facts``: ``{row: [ModelRun of each run]}`` (:func:`inspect_run`) when the caller has them
    (else read here). ``out_dir``: where the leaderboard goes (checked before any work; see
    :mod:`hyperloop_env.utils.outdir`). ``bound``: the clairvoyant of each condition's first ``bound_seeds`` seeds
    (all: None; :func:`hyperloop_env.benchmark.engine.clairvoyant_per_seed`, in this process after the pairs) and
    each row's headroom to it, in the leaderboard (``board["bound"]``) and its report. Returns the leaderboard dict.
    """
    import time

    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose from {', '.join(BACKENDS)}")
    names = check_controllers(suite, controllers)
    if bound:
        plugins.clairvoyant_function()  # ValueError before the work when nothing registered one
    paths = _runs_of(dict(models or {}))
    for row in paths:
        if row in names:
            raise ValueError(f"two rows are named {row!r}: name the model with NAME=PATH")
    od = None
    if out_dir is not None:
        od = out_dir if isinstance(out_dir, OutputDir) else OutputDir(out_dir, "suite", overwrite=overwrite)
        od.check()
    opts = tuple(sorted(dict(model_options or {}).items()))
    given = dict(model_facts or {})  # what a caller already read of each model (the CLI, which warned with it)
    facts: dict[str, list[ModelRun]] = {}
    for row, ps in paths.items():
        f = given.get(row)
        if isinstance(f, ModelRun):
            f = [f]
        if f is None or len(f) != len(ps) or not all(isinstance(r, ModelRun) for r in f):
            f = [inspect_run(suite, p, dict(opts)) for p in ps]
        facts[row] = list(f)
        check_runs(row, facts[row])
    rows: dict = {n: n for n in names}
    runs: dict[str, list[str]] = {n: [n] for n in names}
    for row, ps in paths.items():
        runs[row] = [run_label(row, k, len(ps)) for k in range(len(ps))]
        rows.update({label: ModelSpec(str(Path(p).resolve()), opts) for label, p in zip(runs[row], ps)})
    args, order = [], []
    for c in suite.conditions:
        for label, pol in rows.items():
            args.append((pol, label, suite.env_id, c.rollout_kwargs(), c.scenario, list(c.seeds), None))
            order.append(c.name)
    with contextlib.ExitStack() as stack:
        if od is not None and not isinstance(out_dir, OutputDir):
            stack.enter_context(od)  # the lock, held while the suite runs
        bar = progress_bar(len(args), progress)
        t0 = time.perf_counter()
        results = map_pairs(args, backend, address, max_workers, bar)
        elapsed = time.perf_counter() - t0
        if bar is not None:
            bar.close()
        metrics, records = [], []
        for cond, (ms, recs) in zip(order, results):
            for m in ms:
                m.scenario = cond  # the condition's name is the evaluator's scenario label from here on
            for r in recs:
                r.scenario = cond
            metrics.extend(ms)
            records.extend(recs)
        table = scores.score_table(metrics, [c.name for c in suite.conditions], suite.zero, suite.references)
        single = {row: labels[0] for row, labels in runs.items() if len(labels) == 1}
        several = {row: labels for row, labels in runs.items() if len(labels) > 1}
        # the one-run rows as before (CIs over episodes); each row's bootstrap is its own, so leaving the runs'
        # labels out changes none of their numbers
        alone = dict(table, scores={k: v for k, v in table["scores"].items() if k in single.values()})
        agg = scores.aggregate(alone, reps=bootstrap_reps)
        prof = scores.performance_profiles(alone, reps=min(bootstrap_reps, 1000))
        run_stats = {
            "runs": runs,
            "models": {row: [r.record() for r in fs] for row, fs in facts.items()},
            "aggregates": scores.aggregate_runs(table, several, reps=bootstrap_reps),
            "profiles": scores.run_profiles(table, several, reps=min(bootstrap_reps, 1000)),
            "per_run": scores.per_run_aggregates(table, {row: runs[row] for row in paths}),
            "improvement": scores.improvement_probabilities(table, runs, list(several), reps=bootstrap_reps),
        }
        bounds = None
        if bound:
            shown = [labels[0] for labels in runs.values()]
            bounds = {c.name: bound_summary(clairvoyant_per_seed(suite.env_id, c.rollout_kwargs(), c.scenario,
                                                                 list(c.seeds)[:bound_seeds or None]),
                                            metrics, c.name, shown) for c in suite.conditions}
        board = leaderboard.build(suite, table, agg, prof, metrics, elapsed_s=elapsed, backend=backend,
                                  runs=run_stats, bound=bounds)
        if od is not None:
            od.stage(lambda d: leaderboard.write(d, board, metrics, records))
    return board
