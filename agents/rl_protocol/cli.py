"""``python -m agents.rl_protocol``: train every method's runs (a resumable sweep), score them, write the tables.

Stages (``--stage``, default all, in this order; each one resumes what it finds done):

* ``train``: per method (:data:`agents.rl_protocol.methods.METHODS`) one sweep of ``--runs``
  training runs (training seeds 0 .. runs-1) on ``--backend local|ray``, into
  ``WORK/runs/<method>/`` (:mod:`agents.sweep`: complete runs are skipped, a failed one retried),
  then every finished run's record (model, normalisation, config, run.json, curve.csv) is copied
  to ``OUT/runs/<method>/<run>/``: what the later stages read, and what the repository keeps.
* ``curves``: every published run's (of every method, whatever ``--methods`` names) in-training evaluations (``curve.csv``) as suite scores, IQM over runs
  per env-step count with a bootstrap band: ``OUT/curves.csv`` and ``OUT/curves.png``; and what each
  run cost (wall clock on one core, env-steps/s): ``OUT/runs.csv``.
* ``suite``: the standard suite on every finished run, each method's runs one row
  (``python -m hyperloop_env.benchmark --suite standard --model METHOD=GLOB``), into
  ``OUT/suite/``, and the per-run score table ``OUT/scores.csv``.

Two more stages run only when named (they are not part of ``all``):

* ``tune``: an optuna study per named method (:mod:`agents.rl_protocol.tuning`): ``--trials``
  trials of ``--tune-timesteps`` env steps each, scored on validation seeds (2,000,000 +) of the
  curve conditions, into ``WORK/tune/<method>/`` (resumable) and ``OUT/tuning/<method>/``
  (``trials.csv``, ``best.yml``, ``search_space.json``).
* ``ship``: per named method with at least :data:`MIN_SHIP_RUNS` published runs, the run whose
  learning curve ends highest (the IQM score of its last in-training evaluation, on the curves'
  seeds 1,000,000 +: never the suite's) is copied with its record to
  ``--ship-dir/<method>_<env>/`` (default ``agents/models``) beside ``ship.json``, which names the
  criterion, every run's figure and the runs behind the claim. Fewer runs are refused.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from ..sweep.plan import count_at_least
from .methods import CURVE_CONDITIONS, DEFAULT_METHODS, METHODS, method_dir, parse_methods

STAGES = ("train", "curves", "suite")
#: stages run only when named
EXTRA_STAGES = ("tune", "ship")
#: the training runs behind a policy that ships (issue 22: 10 for every policy that ships)
MIN_SHIP_RUNS = 10
#: the most tuning trials per method
MAX_TRIALS = 1000
#: the most training runs per method
MAX_RUNS = 100


def _methods(text: str) -> list[str]:
    try:
        return parse_methods(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _stages(text: str) -> list[str]:
    names = list(dict.fromkeys(t.strip() for t in text.split(",") if t.strip()))
    if text.strip() == "all":
        return list(STAGES)
    bad = [n for n in names if n not in STAGES + EXTRA_STAGES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"unknown stage(s) {', '.join(bad) or repr(text)}; choose from all, "
                                         f"{', '.join(STAGES + EXTRA_STAGES)}")
    return [s for s in ("tune", *STAGES, "ship") if s in names]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m agents.rl_protocol", allow_abbrev=False,
                                description=__doc__.split("\n\n")[0].split(": ", 1)[1],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog="methods: " + "; ".join(f"{m.name}: {m.description}" for m in METHODS.values()))
    p.add_argument("--out", default="results/rl_protocol",
                   help="the published results: run records, curves, suite, scores.csv (default results/rl_protocol)")
    p.add_argument("--work", default="runs/rl_protocol",
                   help="the training sweeps with their checkpoints and logs (default runs/rl_protocol)")
    p.add_argument("--methods", type=_methods, default=list(DEFAULT_METHODS),
                   help=f"comma-separated methods (default all: {', '.join(DEFAULT_METHODS)})")
    p.add_argument("--runs", type=count_at_least(1, MAX_RUNS), default=5,
                   help=f"training runs per method: training seeds 0 .. runs-1 (default 5, at most {MAX_RUNS})")
    p.add_argument("--stage", type=_stages, default=list(STAGES), help="all (default: "
                   + ", ".join(STAGES) + ") or some of: " + ", ".join(STAGES + EXTRA_STAGES)
                   + " (tune and ship run only when named: tune first, ship last)")
    p.add_argument("--timesteps", default=None, help="env steps of every run (default: each method's config)")
    p.add_argument("--backend", choices=("local", "ray"), default="local", help="the sweep's backend (default local)")
    p.add_argument("--num-cpus", type=count_at_least(1), default=None,
                   help="CPUs of the sweep's pool and of the suite's workers (default: all of this machine's)")
    p.add_argument("--suite-seeds", type=count_at_least(1, 5), default=None,
                   help="the first N seeds of each suite condition (default the suite's 5; fewer: a quicker check)")
    p.add_argument("--trials", type=count_at_least(1, MAX_TRIALS), default=12,
                   help="--stage tune: finished (complete or pruned) trials per method (default 12)")
    p.add_argument("--tune-timesteps", type=count_at_least(1000, 100_000_000), default=1_000_000,
                   help="--stage tune: env steps of each trial (default 1,000,000), evaluated at each quarter")
    p.add_argument("--ship-dir", default="agents/models",
                   help="--stage ship: where the chosen run goes, as <method>_<env>/ (default agents/models)")
    p.add_argument("--overwrite", action="store_true",
                   help="--stage ship: replace a policy this command shipped before (only the files it listed)")
    p.add_argument("--conditions", default=None,
                   help="suite conditions, comma-separated (default all 19; fewer: a quicker check)")
    return p


#: the files of a finished run that are published (small: ~0.2 MB a run)
RECORD_FILES = ("model.zip", "vecnormalize.pkl", "config.yml", "run.json", "curve.csv", "evaluations.csv", "done.json")
#: runs.csv: one row per published run: what it cost (done.json is the sweep's record of the run: its wall clock)
RUN_COLUMNS = ["method", "run", "training_seed", "num_timesteps", "wall_s", "env_steps_per_s", "host", "started",
               "resumed_from"]


def _publish(work: Path, out: Path, name: str) -> int:
    """Copy the finished runs of ``name`` from the sweep to ``out/runs/<name>/<run>/`` (new or changed files only,
    each atomically; nothing else there is touched). Returns the number of runs published."""
    from hyperloop_env.utils.io import atomic_write_bytes

    n = 0
    for d in finished_runs(work / "runs" / name / "runs"):
        dest = out / "runs" / name / d.name
        dest.mkdir(parents=True, exist_ok=True)
        for f in RECORD_FILES:
            src = d / f
            if src.is_file() and (not (dest / f).is_file() or (dest / f).read_bytes() != src.read_bytes()):
                atomic_write_bytes(dest / f, src.read_bytes())
        n += 1
    return n


def _train(args, out: Path) -> int:
    from ..sweep.cli import main as sweep_main

    work = Path(args.work)

    worst = 0
    for name in args.methods:
        m = METHODS[name]
        argv = [*m.train_args(), "--seeds", f"0-{args.runs - 1}" if args.runs > 1 else "1",
                "--backend", args.backend, "--out", str(work / "runs"), "--name", name, "--no-benchmark"]
        if args.timesteps:
            argv += ["--timesteps", str(args.timesteps)]
        if args.num_cpus:
            argv += ["--num-cpus", str(args.num_cpus)]
        print(f"rl_protocol: training {name}: {' '.join(argv)}", flush=True)
        rc = sweep_main(argv)
        worst = max(worst, rc)
        print(f"rl_protocol: {name}: {_publish(work, out, name)} finished run(s) in {out / 'runs' / name}", flush=True)
        if rc == 130:
            return rc
    return worst


def finished_runs(runs: Path, published: bool = False) -> list[Path]:
    """The complete runs under ``runs`` (a sweep's ``runs/``, or with ``published`` a method's directory in
    ``OUT/runs``), in training-seed order."""
    from ..sweep.plan import DONE

    if not runs.is_dir():
        return []
    found = [d for d in runs.iterdir() if (published or (d / DONE).is_file()) and (d / "model.zip").is_file()
             and (d / "run.json").is_file()]
    return sorted(found, key=lambda d: int(d.name.rsplit("seed", 1)[-1]) if d.name.rsplit("seed", 1)[-1].isdigit()
                  else d.name)


def write_run_table(out: Path, methods) -> int:
    """``OUT/runs.csv`` (whole or not at all): each published run's training seed, env steps, wall clock and
    env-steps/s, from its run.json and the sweep's done.json (a run the sweep resumed: the wall clock of its last
    attempt, which trained from ``resumed_from`` env steps on). Every run trains on one thread, but the wall clock is
    what the run took beside whatever else the machine ran then (``started`` says when): on this project's shared
    2-core machine the same config spans 2,000–6,400 env-steps/s. Returns the rows."""
    import csv
    import io
    import json

    from hyperloop_env.utils.io import atomic_write_text

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=RUN_COLUMNS, lineterminator="\n")
    w.writeheader()
    n = 0
    for name in methods:
        for d in finished_runs(method_dir(out, name), published=True):
            run = json.loads((d / "run.json").read_text())
            done = json.loads((d / "done.json").read_text()) if (d / "done.json").is_file() else {}
            steps, wall = run.get("num_timesteps"), done.get("elapsed_s")
            since = done.get("resumed_from") or 0  # a resumed run: its last attempt trained from there
            w.writerow({"method": name, "run": d.name, "training_seed": run.get("seed"), "num_timesteps": steps,
                        "wall_s": f"{wall:.1f}" if wall else "", "env_steps_per_s":
                        f"{(steps - since) / wall:.0f}" if wall and steps and steps > since else "",
                        "host": done.get("host", ""),
                        "started": done.get("started", ""), "resumed_from": since or ""})
            n += 1
    if n:
        atomic_write_text(out / "runs.csv", buf.getvalue())
    return n


def _curves(args, out: Path) -> int:
    from hyperloop_env.benchmark.suite import load_suite

    from .curves import aggregate_curves, anchors, read_curve, reference_levels, run_curve, write_curves
    from .figures import plot_curves

    suite = load_suite("standard")
    conditions = [suite.condition(n) for n in CURVE_CONDITIONS]
    seeds = None
    per_method: dict[str, dict] = {}
    # every method with published runs, whatever --methods names: curves.csv and runs.csv summarise OUT whole
    for name in METHODS:
        per_run = {}
        for d in finished_runs(method_dir(out, name), published=True):
            if (d / "curve.csv").is_file():
                per_run[d.name] = read_curve(d / "curve.csv")
        if per_run:
            per_method[name] = per_run
            if seeds is None:
                first = next(iter(per_run.values()))
                if first:
                    seeds = sorted({m.seed for m in next(iter(first.values()))})
    if not per_method or not seeds:
        print("rl_protocol: no finished run has a curve.csv yet: no curves", file=sys.stderr)
        return 1
    anchor_eps = anchors(out, suite.env_id, conditions, seeds, suite.zero, suite.references)
    rows = {}
    for name, per_run in per_method.items():
        curves = {r: run_curve(c, anchor_eps, conditions, suite.zero, suite.references) for r, c in per_run.items()}
        rows[name] = aggregate_curves(curves)
        print(f"rl_protocol: {name}: {len(curves)} run(s), {len(rows[name])} curve point(s)"
              + (f", last IQM {rows[name][-1]['iqm']:.3f}" if rows[name] else ""), flush=True)
    write_curves(out / "curves.csv", rows)
    write_run_table(out, list(METHODS))
    levels = reference_levels(anchor_eps, conditions, suite.zero, suite.references)
    plot_curves(rows, out / "curves.png", conditions=[c.name for c in conditions], seeds=seeds, levels=levels)
    return 0


def _suite(args, out: Path) -> int:
    from hyperloop_env.benchmark.cli import main as bench_main

    models = []
    for name in args.methods:
        runs = finished_runs(method_dir(out, name), published=True)
        models += [f"{name}={d / 'model.zip'}" for d in runs]
    if not models:
        print("rl_protocol: no finished run yet: no suite", file=sys.stderr)
        return 1
    argv = ["--suite", "standard", "--out", str(out / "suite"), "--overwrite", "--backend", "local"]
    for m in models:
        argv += ["--model", m]
    if args.suite_seeds:
        argv += ["--seeds-per-condition", str(args.suite_seeds)]
    if args.conditions:
        argv += ["--conditions", args.conditions]
    if args.num_cpus:
        argv += ["--workers", str(args.num_cpus)]
    print(f"rl_protocol: the standard suite on {len(models)} run(s)", flush=True)
    rc = bench_main(argv)
    if rc:
        return rc
    from hyperloop_env.benchmark.leaderboard import write_scores_csv

    # the protocol's own copy beside the curves: one row per (method, run, condition, evaluation seed)
    write_scores_csv(out / "suite" / "leaderboard.json", out / "scores.csv", overwrite=True)
    print(f"rl_protocol: wrote {out / 'scores.csv'}", flush=True)
    return 0


def _tune(args, out: Path) -> int:
    from .tuning import tune

    worst = 0
    for name in args.methods:
        try:
            rc = tune(name, Path(args.work), out, args.trials, args.tune_timesteps)
        except ValueError as e:  # a study reopened with another budget: refused before any trial
            print(f"rl_protocol: {e}", file=sys.stderr)
            return 2
        worst = max(worst, rc)
        if rc == 130:
            return rc
    return worst


def _without_machine_paths(name: str, data: bytes) -> bytes:
    """A shipped file without this machine's absolute paths: the repository's root (and the working directory's) in
    run.json's argv, config.yml's reuse line and the model's ``tensorboard_log`` become repository-relative. The
    weights are untouched (only the zip's ``data`` JSON member is rewritten)."""
    import io
    import zipfile

    roots = sorted({str(Path(__file__).resolve().parents[2]), str(Path.cwd().resolve())}, key=len, reverse=True)

    def scrub(b: bytes) -> bytes:
        for r in roots:
            b = b.replace((r + os.sep).encode(), b"").replace(r.encode(), b".")
        return b

    if name.endswith(".zip"):
        src = zipfile.ZipFile(io.BytesIO(data))
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as dst:
            for info in src.infolist():
                member = src.read(info.filename)
                dst.writestr(info, scrub(member) if info.filename == "data" else member)
        return buf.getvalue()
    if name.endswith((".json", ".yml", ".csv")):
        return scrub(data)
    return data


def _ship(args, out: Path) -> int:
    import json

    from hyperloop_env.benchmark.suite import load_suite
    from hyperloop_env.utils.outdir import OutputDir, OutputDirError

    from scipy.stats import trim_mean

    from .curves import ANCHOR_FILE, anchors, read_curve, run_curve

    suite = load_suite("standard")
    conditions = [suite.condition(n) for n in CURVE_CONDITIONS]
    worst = 0
    for name in args.methods:
        runs = [d for d in finished_runs(method_dir(out, name), published=True) if (d / "curve.csv").is_file()]
        if len(runs) < MIN_SHIP_RUNS:
            print(f"rl_protocol: ship {name}: {len(runs)} finished run(s) with a curve; a policy ships with at least "
                  f"{MIN_SHIP_RUNS} behind it: nothing shipped", file=sys.stderr)
            worst = max(worst, 1)
            continue
        dest = Path(args.ship_dir) / f"{name}_{suite.env_id.split('/')[-1]}"
        try:  # before the anchors (minutes of reference rollouts when they are not cached)
            OutputDir(dest, "rl_protocol", overwrite=args.overwrite).check()
        except OutputDirError as e:
            print(f"rl_protocol: ship {name}: {e}", file=sys.stderr)
            worst = max(worst, 2)
            continue
        curves = {d: read_curve(d / "curve.csv") for d in runs}
        seeds = sorted({m.seed for c in curves.values() for eps in c.values() for m in eps})
        if not (out / ANCHOR_FILE).is_file():
            print(f"rl_protocol: ship {name}: computing the curves' anchors ({out / ANCHOR_FILE})", flush=True)
        anchor_eps = anchors(out, suite.env_id, conditions, seeds, suite.zero, suite.references)
        figures = {}
        for d, c in curves.items():
            scored = run_curve(c, anchor_eps, conditions, suite.zero, suite.references)
            if scored:
                last = max(scored)
                figures[d] = (last, float(trim_mean(np.asarray(scored[last]["scores"]), 0.25)))
        if len(figures) < MIN_SHIP_RUNS:
            print(f"rl_protocol: ship {name}: only {len(figures)} run(s) have a complete evaluation: nothing shipped",
                  file=sys.stderr)
            worst = max(worst, 1)
            continue
        chosen = max(figures, key=lambda d: (figures[d][1], -runs.index(d)))
        run_json = json.loads((chosen / "run.json").read_text())
        record = {"method": name, "description": METHODS[name].description, "chosen_run": chosen.name,
                  "training_seed": run_json.get("seed"), "runs": len(runs),
                  "criterion": "the highest IQM score of the last in-training evaluation (curve.csv: conditions "
                               f"{', '.join(CURVE_CONDITIONS)} on seeds {', '.join(map(str, seeds))}; never the "
                               "suite's seeds), ties to the lowest training seed",
                  "per_run": {d.name: {"num_timesteps": figures[d][0], "curve_iqm": round(figures[d][1], 6)}
                              for d in runs if d in figures},
                  "records": str(method_dir(out, name)),
                  "suite": str(out / "suite" / "leaderboard.md")}

        def build(staging: Path, chosen=chosen, record=record):
            for f in RECORD_FILES:
                if (chosen / f).is_file():
                    (staging / f).write_bytes(_without_machine_paths(f, (chosen / f).read_bytes()))
            (staging / "ship.json").write_text(json.dumps(record, indent=1) + "\n")

        try:
            with OutputDir(dest, "rl_protocol", overwrite=args.overwrite) as od:
                od.stage(build)
        except OutputDirError as e:
            print(f"rl_protocol: ship {name}: {e}", file=sys.stderr)
            worst = max(worst, 2)
            continue
        print(f"rl_protocol: ship {name}: {chosen.name} (curve IQM {figures[chosen][1]:.3f}, the best of "
              f"{len(figures)} runs) -> {dest}", flush=True)
    return worst


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.num_cpus and args.num_cpus > (os.cpu_count() or 1):
        parser.error(f"--num-cpus: expected at most this machine's {os.cpu_count() or 1} CPUs, got {args.num_cpus}")
    if "tune" in args.stage:
        from .tuning import search_space

        for name in args.methods:
            try:
                search_space(name)
            except ValueError as e:
                parser.error(f"--methods: {e}")
    out = Path(args.out)
    rc = 0
    for stage in args.stage:
        rc = max(rc, {"train": _train, "curves": _curves, "suite": _suite, "tune": _tune,
                      "ship": _ship}[stage](args, out))
        if rc == 130:
            break
    return rc
