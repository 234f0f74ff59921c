"""The sweep's command line and its run: from ``train.py``'s command line to the aggregated report.

:func:`is_sweep_argv` and :func:`dispatch` (``train.py`` hands a sweep here), :func:`build_parser`,
the driver (:func:`_run`: plan the trials, skip the complete ones, run the rest on a backend,
aggregate, report) and :func:`main`."""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import time
from pathlib import Path

from hyperloop_env.utils.io import atomic_write_text, read_json
from hyperloop_env.utils.outdir import HELP_TEXT as _OUT_HELP
from hyperloop_env.utils.outdir import OutputDir, OutputDirError, read_manifest

from ..train.cli import MAX_THREADS
from ..train.cli import build_parser as train_parser
from ..train.cli import main as train_main
from ..train.common import CLIError as TrainCLIError
from ..train.envs import env_short_name, resolve_env_id
from ..train.prepare import check_name
from ..train.rundir import write_adopted_manifest
from .aggregation import aggregate
from .backends import LocalBackend, RayBackend, run_trials
from .plan import (DONE, FAIL_ENV, MAX_RETRIES, MAX_SWEEP_SEEDS, CLIError, TrialSpec, check_train_args,
                   count_at_least, is_complete, parse_algos, parse_fail_spec, parse_seconds, parse_train_seeds,
                   shared_train_args)
from .process import sigterm_as_interrupt
from .report import fmt_ci, write_report


EXIT_INTERRUPTED = 130


# --------------------------------------------------------------------------- dispatch from train.py


_SWEEP_ONLY = ("--seeds", "--backend", "--address", "--cpus-per-trial", "--max-retries", "--num-cpus",
               "--trial-timeout")


def is_sweep_argv(argv) -> bool:
    """True when a ``train.py`` command line asks for a sweep.

    A sweep flag (``--seeds``, ``--backend``, ``--address``, ``--cpus-per-trial``,
    ``--max-retries``, ``--num-cpus``, ``--trial-timeout``) or several algorithms
    (``--algo sac,ppo``).
    """
    argv = [str(a) for a in (argv or [])]
    for i, a in enumerate(argv):
        flag = a.split("=", 1)[0]
        if flag in _SWEEP_ONLY:
            return True
        if flag == "--algo":
            value = a.split("=", 1)[1] if "=" in a else (argv[i + 1] if i + 1 < len(argv) else "")
            if "," in value:
                return True
    return False


def dispatch(argv=None) -> int:
    """``train.py``'s entry point: a sweep (:func:`main`) or one run (:func:`agents.train.main`).

    ``train.py --help`` shows both: the one-run flags and the sweep's own (:func:`add_sweep_arguments`).
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    if is_sweep_argv(argv):
        return main(argv)
    if any(a in ("-h", "--help") for a in argv):
        p = train_parser()
        add_sweep_arguments(p.add_argument_group(
            "a sweep",
            "Any of these flags, or --algo with several algorithms (--algo sac,ppo), makes train.py run a sweep: "
            "every (algo, seed) is one run, into <out>/<name>/runs/<algo>_seed<k>/, then one aggregated report. "
            "The one-run flags --env, --timesteps, --config, --env-kwargs, --n-envs, --residual, --eval-seeds, "
            "--scenarios, --no-benchmark, --threads and --device are passed to every run; --out, --name and "
            "--overwrite apply to the sweep's directory. More: python -m agents.sweep --help."))
        p.print_help()
        return 0
    return train_main(argv)


# --------------------------------------------------------------------------- arguments


def add_sweep_arguments(g) -> None:
    """The sweep-only flags (:data:`_SWEEP_ONLY`), on a parser or an argument group."""
    g.add_argument("--seeds", type=parse_train_seeds, default=[0],
                   help=f"training seeds: N (0..N-1), A-B or A,B,C (default 0; at most {MAX_SWEEP_SEEDS} seeds, each "
                        "below 1000000)")
    g.add_argument("--backend", choices=("local", "ray"), default=None,
                   help="local: a process pool on this machine (the default); ray: Ray tasks (the default "
                        "with --address)")
    g.add_argument("--address", default=None,
                   help="Ray cluster to join (auto, HOST:PORT, ray://HOST:10001); default: start a local instance")
    g.add_argument("--num-cpus", type=count_at_least(1), default=None,
                   help="CPUs of the local pool or local Ray instance (default, and at most: all of this machine's)")
    g.add_argument("--cpus-per-trial", type=count_at_least(1), default=1,
                   help="CPUs reserved by each trial (default 1); trials at once = CPUs // this")
    g.add_argument("--max-retries", type=count_at_least(0, MAX_RETRIES), default=1,
                   help=f"attempts after a failure (default 1, at most {MAX_RETRIES})")
    g.add_argument("--trial-timeout", type=parse_seconds, default=None, metavar="S",
                   help="stop (and count as failed) an attempt running longer than S seconds")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="train.py (sweep)", allow_abbrev=False,  # --seed must not pass for --seeds
        description="Train every (algo, seed) of a sweep as one train.py run, on Ray or a local process pool, "
                    "then aggregate the runs into one report (DIR/SWEEP/sweep.json, report.md, figures/).",
        epilog="The sweep directory: " + _OUT_HELP + " Re-running the same command continues a sweep (complete "
               "runs are skipped); other training arguments under the same name are refused.",
    )
    g = p.add_argument_group("sweep")
    g.add_argument("--algo", type=parse_algos, default=["sac"], help="comma-separated algorithms (default sac)")
    add_sweep_arguments(g)
    g.add_argument("--out", default="runs", help="parent folder of the sweep (default runs/)")
    g.add_argument("--name", default=None, help="sweep name (default sweep_<algos>_<env>)")
    g.add_argument("--overwrite", action="store_true",
                   help="write into a directory another command wrote, replacing only the files its manifest "
                        "lists. " + _OUT_HELP)
    t = p.add_argument_group("passed to every train.py run (see python train.py --help)")
    t.add_argument("--env", default=None, help="env id")
    t.add_argument("--timesteps", default=None, help="total env steps of each run")
    t.add_argument("--config", default=None, metavar="PATH", help="YAML overriding the default hyperparameters")
    t.add_argument("--env-kwargs", default=None, metavar="JSON", help="env arguments (JSON) of each run")
    t.add_argument("--n-envs", default=None, help="parallel envs of each run")
    t.add_argument("--residual", action="store_true", help="residual agents on lead_pd")
    t.add_argument("--eval-seeds", default=None, help="final benchmark seeds (the same for every run)")
    t.add_argument("--scenarios", default=None, help="final benchmark scenarios, comma-separated")
    t.add_argument("--no-benchmark", action="store_true", help="skip each run's final benchmark")
    t.add_argument("--threads", type=count_at_least(1, MAX_THREADS), default=1,
                   help="torch threads of each run (default 1; fixed, so that results do not depend on the "
                        "CPUs a trial gets)")
    t.add_argument("--device", default="cpu")
    t.add_argument("--no-progress", action="store_true", help="accepted for train.py's sake; trials never show "
                                                               "progress bars")
    return p


# --------------------------------------------------------------------------- main


def _check_sweep_args(od: OutputDir, train_args: list[str]):
    sweep_dir = od.path
    path = sweep_dir / "sweep_args.json"
    saved = read_json(path)
    if saved is not None and saved.get("train_args") != train_args:
        raise CLIError(f"{sweep_dir} was run with other training arguments:\n  then: {' '.join(saved['train_args'])}"
                       f"\n  now:  {' '.join(train_args)}\nits complete runs would be mixed with new ones; choose "
                       "another --name (or --out)")
    if saved is None:
        od.claim("sweep_args.json")
        atomic_write_text(path, json.dumps({"train_args": train_args}, indent=2))


def _adopt_legacy_sweep(sweep_dir: Path) -> None:
    """A sweep directory written before manifests (it has sweep_args.json): list the sweep's own files."""
    if not (sweep_dir / "sweep_args.json").is_file() or read_manifest(sweep_dir) is not None:
        return
    listed = [str(p.relative_to(sweep_dir)) for p in sorted(sweep_dir.rglob("*")) if p.is_file() and (
        p.parent == sweep_dir and p.name in ("sweep_args.json", "sweep.json", "report.md")
        or p.relative_to(sweep_dir).parts[0] in ("figures", "logs")
        or (p.parent.parent == sweep_dir / "runs" and p.name == DONE))]
    write_adopted_manifest(sweep_dir, "sweep", listed, "agents.sweep")


def _run(args) -> int:
    try:
        env_id = resolve_env_id(args.env)
    except TrainCLIError as e:
        raise CLIError(str(e)) from None
    if args.backend == "ray":
        try:
            __import__("ray")  # before anything is written
        except ImportError:
            raise CLIError("--backend ray needs Ray: pip install 'hyperloop_env[distributed]' "
                           "(or use --backend local)") from None
    if args.num_cpus and not args.address and args.num_cpus > (os.cpu_count() or 1):
        # more worker processes than CPUs only slow each trial down (and can exhaust this machine's memory)
        raise CLIError(f"--num-cpus: expected at most this machine's {os.cpu_count() or 1} CPUs, got {args.num_cpus}")
    name = args.name or f"sweep_{'-'.join(args.algo)}_{env_short_name(env_id)}"
    try:
        check_name(name)  # a plain directory name under --out, as train.py's --name
    except TrainCLIError as e:
        raise CLIError(str(e)) from None
    train_args = shared_train_args(args, env_id)
    check_train_args(train_args, args.algo)
    fail = parse_fail_spec(os.environ.get(FAIL_ENV))
    sweep_dir = Path(args.out).resolve() / name
    num_cpus = args.num_cpus or os.cpu_count() or 1
    t0 = time.perf_counter()
    _adopt_legacy_sweep(sweep_dir)
    try:
        OutputDir(sweep_dir, "sweep", overwrite=args.overwrite, resume=True).check()
    except OutputDirError as e:
        raise CLIError(str(e)) from None
    with OutputDir(sweep_dir, "sweep", overwrite=args.overwrite, resume=True) as od:  # one driver per sweep directory
        _check_sweep_args(od, train_args)
        trials, specs = [], []
        for algo in args.algo:
            for seed in args.seeds:
                spec = TrialSpec(algo, seed, str(sweep_dir), tuple(train_args), threads=args.threads,
                                 cpus=args.cpus_per_trial, timeout_s=args.trial_timeout)
                t = {"algo": algo, "seed": seed, "name": spec.name, "run_dir": f"runs/{spec.name}",
                     "status": "pending", "attempts": 0, "errors": [], "elapsed_s": None, "host": None}
                if is_complete(spec.run_dir):
                    done = read_json(spec.run_dir / DONE) or {}
                    t.update(status="skipped", elapsed_s=done.get("elapsed_s"), host=done.get("host"),
                             attempts=done.get("attempt"))
                else:
                    specs.append(spec)
                    od.claim(f"logs/{spec.name}.log")  # the trial appends to it
                trials.append(t)
        skipped = [t["name"] for t in trials if t["status"] == "skipped"]
        print(f"sweep {name}: {len(trials)} trials ({', '.join(args.algo)} x seeds "
              f"{', '.join(map(str, args.seeds))}) -> {sweep_dir}", flush=True)
        if skipped:
            print(f"skipping {len(skipped)} complete run(s): {', '.join(skipped)}", flush=True)
        if specs:
            if args.backend == "ray":
                backend = RayBackend(args.address, None if args.address else num_cpus, args.cpus_per_trial)
                where = f"Ray ({args.address or f'local instance, {num_cpus} CPUs'})"
            else:
                slots = max(1, num_cpus // args.cpus_per_trial)
                backend = LocalBackend(min(slots, len(specs)))
                where = f"a local pool of {backend.slots} process(es)"
            print(f"running {len(specs)} trial(s) on {where}, {args.cpus_per_trial} CPU(s) each, "
                  f"up to {1 + args.max_retries} attempt(s)", flush=True)
            outcomes = {t["name"]: t for t in trials}
            try:
                with sigterm_as_interrupt():  # a kill or a scheduler's SIGTERM stops the trials as Ctrl-C does
                    run_trials(backend, specs, args.max_retries, fail, outcomes)
            except KeyboardInterrupt:
                n = sum(is_complete(sweep_dir / t["run_dir"]) for t in trials)
                _record_done(od, trials)
                print(f"\ninterrupted: {n}/{len(trials)} runs complete in {sweep_dir / 'runs'}; run the same "
                      "command again to continue", file=sys.stderr, flush=True)
                return EXIT_INTERRUPTED
        _record_done(od, trials)
        meta = {"name": name, "env_id": env_id, "algos": args.algo, "seeds": args.seeds, "backend": args.backend,
                "address": args.address, "cpus_per_trial": args.cpus_per_trial, "max_retries": args.max_retries,
                "train_args": train_args, "finished": datetime.datetime.now().isoformat(timespec="seconds"),
                "driver_elapsed_s": time.perf_counter() - t0}
        agg = aggregate(sweep_dir, trials, meta)
        agg["meta"]["driver_elapsed_s"] = time.perf_counter() - t0
        path = write_report(od, agg)
    failed = [t["name"] for t in trials if t["status"] == "failed"]
    _print_summary(agg)
    print(f"wrote {path}, {sweep_dir / 'report.md'} ({time.perf_counter() - t0:.0f} s)", flush=True)
    if failed:
        print(f"{len(failed)} trial(s) failed: {', '.join(failed)} (see {sweep_dir / 'logs'}); re-run the same "
              "command to retry them", file=sys.stderr, flush=True)
        return 1
    return 0


def _record_done(od: OutputDir, trials: list[dict]) -> None:
    """List each complete trial's done.json (written by the trial) in the sweep's manifest."""
    done = [f"{t['run_dir']}/{DONE}" for t in trials if is_complete(od.path / t["run_dir"])]
    new = [d for d in done if d not in od.listed()]
    if new:
        od.record(new)


def _print_summary(agg: dict):
    lines = []
    for algo, by_sc in agg["summary"].items():
        cells = [f"{sc} {fmt_ci(e['wk_rms_m_s2'])}" for sc, e in by_sc.items()]
        lines.append(f"  {algo:>14} ({next(iter(by_sc.values()))['n_seeds']} seeds): " + ", ".join(cells))
    for ctrl, by_sc in agg["baselines"].items():
        lines.append(f"  {ctrl:>14}: " + ", ".join(f"{sc} {fmt_ci(e['wk_rms_m_s2'])}" for sc, e in by_sc.items()))
    if lines:
        print("Wk-weighted RMS body acceleration [m/s^2], mean ± 95 % CI:")
        print("\n".join(lines))


def main(argv=None) -> int:
    """Entry point of a sweep; returns the exit status (0: every trial complete, 1: some failed, 130: interrupted)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.backend is None:
        args.backend = "ray" if args.address else "local"
    elif args.address and args.backend != "ray":
        parser.error("--address is a Ray cluster address: it needs --backend ray")
    try:
        return _run(args)
    except (CLIError, OutputDirError) as e:
        parser.exit(2, f"{parser.prog}: error: {e}\n")
