"""``python -m hyperloop_env.benchmark``: the command line of the one-off benchmark and of the suite.

``--controllers``/``--model``/``--scenarios``/``--seeds`` run :func:`hyperloop_env.benchmark.engine.run_benchmark`;
``--suite`` runs :func:`hyperloop_env.benchmark.suite.run_suite` and writes the leaderboard. Every argument
is checked before any work.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from hyperloop_env import POD_ID, plugins
from hyperloop_env.benchmark import suite as suite_mod
from hyperloop_env.benchmark.engine import BACKENDS, DEFAULT_CONTROLLERS, ModelSpec, load_model_policy, run_benchmark
from hyperloop_env.envs.core import SCENARIOS
from hyperloop_env.metrics.evaluation import EVAL_SEED_BASE, MAX_SEEDS, parse_seed_spec
from hyperloop_env.utils.cli import bounded_int
from hyperloop_env.utils.outdir import HELP_TEXT as _OUT_HELP
from hyperloop_env.utils.outdir import OutputDir, OutputDirError

#: ceilings of the command line's counts (in --help; checked while parsing, before anything is allocated)
MAX_BOOTSTRAP_REPS = 100_000
MAX_WORKERS = 256


def parse_seeds(text: str) -> list[int]:
    """``N`` (N evaluation seeds from EVAL_SEED_BASE), ``a-b`` or ``a,b,c``; at most :data:`MAX_SEEDS` seeds."""
    text = text.strip()
    try:
        spec = parse_seed_spec(text)
    except ValueError as e:
        if "more than the limit" in str(e):
            raise argparse.ArgumentTypeError(f"--seeds {e}") from None
        raise argparse.ArgumentTypeError(f"--seeds must be N >= 1, A-B or A,B,C; got {text!r}") from None
    if isinstance(spec, int):
        if spec >= EVAL_SEED_BASE:  # looks like a seed: say how it is read
            raise argparse.ArgumentTypeError(
                f"--seeds {text} is read as a count of seeds ({spec:,} seeds from {EVAL_SEED_BASE:,}), more than the "
                f"limit of {MAX_SEEDS:,}; for the one seed {text} write {text}-{text}")
        if spec > MAX_SEEDS:
            raise argparse.ArgumentTypeError(f"--seeds {text}: {spec:,} seeds is more than the limit of {MAX_SEEDS:,}")
        return list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + spec))
    return spec


def check_env_kwargs(env_id: str, env_kwargs: dict) -> None:
    """Build the env once with ``env_kwargs``: its own TypeError/ValueError (unknown or bad argument) as a ValueError."""
    import gymnasium as gym

    try:
        gym.make(env_id, **env_kwargs).close()
    except (TypeError, ValueError) as e:
        raise ValueError(f"--env-kwargs: {e}") from None


def build_parser():
    p = argparse.ArgumentParser(prog="python -m hyperloop_env.benchmark", description="Benchmark comparison of controllers (classical and learned) on seeded scenarios.")
    p.add_argument("--controllers", default=",".join(DEFAULT_CONTROLLERS),
                   help="comma-separated controllers registered in hyperloop_env.plugins (the baselines: passive, "
                        "lead, lead_pd, skyhook, lqr (tuned), lqr_default, lqg, preview_lqr, mpc); '' for none")
    p.add_argument("--model", action="append", default=[], metavar="PATH.zip|PATH.onnx",
                   help="a trained SB3 model to include (repeatable; NAME=PATH names the row). With --suite, the "
                        "same NAME repeated, or NAME=GLOB (quoted, e.g. 'sac=runs/sac_*/model.zip'), is a set of "
                        "training runs of one method: one row, aggregated over its runs (CIs over runs)")
    p.add_argument("--without-normalization", action="store_true",
                   help="the --model(s) were trained without VecNormalize: evaluate them although no "
                        "vecnormalize.pkl lies beside them (otherwise a missing file is an error)")
    p.add_argument("--suite", default=None, metavar="NAME|FILE.yaml",
                   help="run a suite of named conditions instead of --env/--env-kwargs/--scenarios/--seeds: "
                        "'standard' (hyperloop_env/benchmark/suites/standard.yaml) or a YAML file of your own; writes "
                        "leaderboard.md/.json with normalised scores beside the per-condition report")
    p.add_argument("--conditions", default=None, help="with --suite: only these conditions (comma-separated)")
    p.add_argument("--seeds-per-condition", type=bounded_int("--seeds-per-condition", suite_mod.MAX_SEEDS_PER_CONDITION,
                                                               "seeds per suite condition"), default=None,
                   help="with --suite: the first N of each condition's seeds (a quicker, less precise run); at most "
                        f"{suite_mod.MAX_SEEDS_PER_CONDITION}")
    p.add_argument("--bootstrap-reps", type=bounded_int("--bootstrap-reps", MAX_BOOTSTRAP_REPS), default=2000,
                   help="with --suite: stratified-bootstrap resamples of the aggregate CIs (default 2000, at most "
                        f"{MAX_BOOTSTRAP_REPS:,})")
    p.add_argument("--env", default=None, help=f"env id (default {POD_ID})")
    p.add_argument("--env-kwargs", default=None, help="JSON dict of env arguments, e.g. '{\"actuators\": \"ideal\"}'")
    p.add_argument("--scenarios", default=None, help=f"comma-separated (default: all: {','.join(SCENARIOS)})")
    p.add_argument("--seeds", type=parse_seeds, default=None,
                   help=f"N (N seeds from {EVAL_SEED_BASE}), A-B or A,B,C (default 5); at most {MAX_SEEDS:,} seeds "
                        f"(a bare N is always a count: the one seed {EVAL_SEED_BASE} is {EVAL_SEED_BASE}-{EVAL_SEED_BASE})")
    p.add_argument("--reference", default=None,
                   help="controller for paired differences: one of those evaluated, or 'none' (default: passive, "
                        "when it is evaluated)")
    p.add_argument("--out", default="benchmark_out",
                   help="output directory (metrics.json, metrics.csv, report.md, figures/). " + _OUT_HELP)
    p.add_argument("--overwrite", action="store_true",
                   help="replace the files a previous run listed in --out's manifest (never other files)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--analysis", action="store_true",
                   help="add each controller's and model's frequency response to report.md (python -m "
                        "hyperloop_env.analysis: stepped-sine transmissibility against UTACV, margins of the linear "
                        "ones; files in --out/analysis/; about a minute per controller, several for mpc)")
    p.add_argument("--bound", action="store_true",
                   help="add the clairvoyant of each evaluated episode (baselines.clairvoyant: the best controller "
                        "found that knows the whole track in advance, a QP plan realised on the env in closed loop; "
                        "feasible, NOT a certified lower bound) and each row's 'headroom to the bound' in report.md "
                        "and metrics.json (with --suite, in leaderboard.md/.json). The pod with physical actuators at "
                        "a constant speed only (elsewhere it says why not). Costs about 30 s of one core per 5 s "
                        "episode at the default hardware, minutes with a 50 kN actuator; cached on disk (the user "
                        "cache's clairvoyant/), so a rerun of the same episodes is free; --bound-seeds N limits it")
    p.add_argument("--bound-seeds", type=bounded_int("--bound-seeds", MAX_SEEDS, "seeds for --bound"), default=None,
                   help="with --bound: only the first N seeds of each scenario (suite: of each condition) get the "
                        "clairvoyant (default: all); the headroom to it compares each row on those seeds")
    p.add_argument("--backend", choices=BACKENDS, default="serial",
                   help="serial (in-process, default), local (process pool) or ray: spread the (controller, "
                        "scenario) pairs over workers")
    p.add_argument("--address", default=None, help="Ray cluster address (auto or HOST:PORT; default: a local "
                                                   "Ray instance)")
    p.add_argument("--workers", type=bounded_int("--workers", MAX_WORKERS), default=None,
                   help="local: pool size; ray without --address: CPUs of the local instance (default: all CPUs; "
                        f"at most {MAX_WORKERS})")
    return p


def main(argv=None) -> int:
    import gymnasium as gym

    import hyperloop_env  # noqa: F401  (registers the ids)

    parser = build_parser()
    args = parser.parse_args(argv)
    if args.bound_seeds is not None and not args.bound:
        parser.error("--bound-seeds needs --bound")
    if args.suite is not None:
        return _main_suite(parser, args)
    for flag, value in (("--conditions", args.conditions), ("--seeds-per-condition", args.seeds_per_condition)):
        if value is not None:
            parser.error(f"{flag} needs --suite")
    args.env = args.env or POD_ID
    args.env_kwargs = "{}" if args.env_kwargs is None else args.env_kwargs
    args.scenarios = ",".join(SCENARIOS) if args.scenarios is None else args.scenarios
    args.seeds = parse_seeds("5") if args.seeds is None else args.seeds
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
            parser.error(f"two rows are named {name!r}: name the model with NAME=PATH (several training runs of one "
                         "method, the same NAME repeated or NAME=GLOB, are aggregated by --suite)")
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
                            address=args.address, max_workers=args.workers, overwrite=args.overwrite,
                            analysis=args.analysis, bound=args.bound, bound_seeds=args.bound_seeds)
    except OutputDirError as e:
        print(f"benchmark: error: {e}", file=sys.stderr)
        return 2
    except ValueError as e:
        parser.error(str(e))
    bound = (f", the clairvoyant (--bound) in {res['meta']['bound_elapsed_s']:.0f} s"
             if "bound_elapsed_s" in res["meta"] else "")
    print(f"benchmark: {len(res['rows'])} episodes in {res['meta']['elapsed_s']:.1f} s{bound}; "
          f"wrote {Path(args.out).resolve()}/report.md, metrics.json, metrics.csv")
    return 0


_GLOB_CHARS = frozenset("*?[")


def _natural_key(path: str):
    """run2 before run10: digit runs compared as numbers."""
    import re

    return [(0, int(t), "") if t.isdigit() else (1, 0, t) for t in re.split(r"(\d+)", path)]


def expand_model_args(specs) -> dict[str, list[str]]:
    """``--model`` values of a suite run as ``{row: [model path of each run]}``.

    ``NAME=PATH`` repeated with one NAME, or ``NAME=GLOB`` (``*``, ``?``, ``[``: its matches in natural
    order, run2 before run10), gives the training runs of one method, in the order given. A bare ``PATH``
    is one model named after its file stem. ValueError (naming the value) for a glob that matches nothing,
    a NAME with ``#``, an empty NAME or PATH, or a bare PATH whose stem names another row (``runs/a/model.zip``
    and ``runs/b/model.zip`` are both ``model``: give the NAME, and the same NAME makes them runs of one method).
    """
    import glob

    out: dict[str, list[str]] = {}
    bare: set = set()
    for spec in specs:
        name, eq, path = spec.rpartition("=")
        if not path:
            raise ValueError(f"--model {spec!r}: no path after '='")
        if eq and not name:
            raise ValueError(f"--model {spec!r}: an empty NAME before '='")
        if not eq:
            name = Path(path).stem
            if name in out:
                raise ValueError(f"two rows are named {name!r} (--model {spec}): name the model with NAME=PATH (the "
                                 "same NAME repeated makes the models runs of one method)")
            bare.add(name)
        elif name in bare:
            raise ValueError(f"two rows are named {name!r}: name the model with NAME=PATH")
        if suite_mod.RUN_SEPARATOR in name:
            raise ValueError(f"--model {spec!r}: {suite_mod.RUN_SEPARATOR!r} in a NAME is reserved for run labels")
        if _GLOB_CHARS & set(path):
            if not eq:
                raise ValueError(f"--model {spec!r}: a glob needs a NAME (NAME=GLOB): its matches are the runs of "
                                 "one method")
            matches = sorted((m for m in glob.glob(path, recursive=True) if Path(m).is_file()), key=_natural_key)
            if not matches:
                raise ValueError(f"--model {name}={path}: the glob matches no file")
            out.setdefault(name, []).extend(matches)
        else:
            out.setdefault(name, []).append(path)
    return out


def _check_backend_flags(parser, args) -> None:
    """--address and --workers only with the backends that use them (the benchmark's and the suite's)."""
    if args.address and args.backend != "ray":
        parser.error("--address is a Ray cluster address: it needs --backend ray")
    if args.workers is not None and args.backend == "serial":
        parser.error("--workers sets the pool size of --backend local or ray; the serial backend has none")


def _main_suite(parser, args) -> int:
    """``--suite``: every controller and model in every condition; the leaderboard."""
    for flag, value in (("--env", args.env), ("--env-kwargs", args.env_kwargs), ("--scenarios", args.scenarios),
                        ("--seeds", args.seeds), ("--reference", args.reference)):
        if value is not None:
            parser.error(f"{flag} cannot be combined with --suite: the suite file sets each condition's env, "
                         "scenario and seeds, and scores against its zero and references")
    _check_backend_flags(parser, args)
    if args.analysis:
        parser.error("--analysis is for the one-off benchmark (--controllers/--model), not --suite")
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
    model_opts = {"without_normalization": True} if args.without_normalization else {}
    try:
        models = expand_model_args(args.model)
    except ValueError as e:
        parser.error(str(e))
    for name in models:
        if name in rows:
            parser.error(f"two rows are named {name!r}: the model's NAME collides with a controller row of the suite "
                         f"(it evaluates {', '.join(rows)}); name the model with another NAME=PATH")
    facts = {}
    for name, paths in models.items():
        facts[name] = []
        for path in paths:
            try:
                facts[name].append(suite_mod.inspect_run(s, path, model_opts))  # one load: it fits, where trained
            except (FileNotFoundError, ValueError, OSError) as e:
                parser.error(f"cannot load model {path!r}: {e}")
        try:
            suite_mod.check_runs(name, facts[name])
        except (ValueError, OSError) as e:
            parser.error(str(e))
    try:
        OutputDir(args.out, "suite", overwrite=args.overwrite).check()
        for name, runs in facts.items():
            for run in runs:
                bad = {c: r for c, r in run.out_of_distribution.items() if r}
                if bad:
                    first = next(iter(bad.values()))
                    print(f"benchmark: warning: model {name} ({run.path}) is evaluated out of its training "
                          f"distribution in {len(bad)} of {len(s.conditions)} conditions (e.g. {'; '.join(first)}); "
                          "the leaderboard marks them", file=sys.stderr)
        board = suite_mod.run_suite(s, controllers, models, backend=args.backend, address=args.address,
                                    max_workers=args.workers, out_dir=args.out, overwrite=args.overwrite,
                                    progress=not args.no_progress, bootstrap_reps=args.bootstrap_reps,
                                    model_options=model_opts, model_facts=facts, bound=args.bound,
                                    bound_seeds=args.bound_seeds)
    except OutputDirError as e:
        print(f"benchmark: error: {e}", file=sys.stderr)
        return 2
    except ValueError as e:  # e.g. --bound with no clairvoyant registered: refused before the work, named
        parser.error(str(e))
    print("\n".join(board["finding"]))
    print(f"benchmark: suite {s.name}: {len(s.conditions)} conditions in {board['elapsed_s']:.0f} s; wrote "
          f"{Path(args.out).resolve()}/leaderboard.md, leaderboard.json, scores.csv, report.md")
    return 0

