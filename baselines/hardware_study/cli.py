"""``python -m baselines.hardware_study --out DIR``: the command line of the hardware study."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

from hyperloop_env.metrics.evaluation import parse_seed_spec
from hyperloop_env.utils.io import atomic_write_text, jsonable
from hyperloop_env.utils.outdir import OutputDir, OutputDirError

from .grid import HardwarePoint, default_grid, quick_grid
from .study import (
    ALL_CONTROLLERS,
    BACKENDS,
    StudyConfig,
    collect_rows,
    read_unit,
    run_units,
    unit_file,
    unit_text,
    units_of,
    write_points_csv,
)

TOOL = "hardware_study"
#: the most seeds and points one run may ask for (each unit's cost grows with both)
MAX_SEEDS = 32
#: ``clairvoyant_bound`` (the relaxed QP) is left out of both by default: its optimum is ~0 wherever the
#: hull's lag-free "damper" can cancel the track, and OSQP's values of it are tolerance artefacts
#: (docs/hardware_study.md)
QUICK = dict(seeds="8500000", episode_s=2.0, controllers=("passive", "passive_best", "lqg", "preview_lqr",
                                                          "clairvoyant"), iterations=8, passive_grid=2)
DEFAULT = dict(seeds="8500000-8500001", episode_s=2.0,
               controllers=("passive", "passive_best", "lqg", "preview_lqr", "mpc", "clairvoyant"), iterations=12,
               passive_grid=3)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m baselines.hardware_study",
        description="What hardware makes the pod comfortable: a grid over the actuator's force limit and bandwidth, "
                    "the damper's bandwidth and range and the speed; at each point the references re-designed for "
                    "that hardware, the best passive secondary and the clairvoyant bound, on held-out seeds. Writes "
                    "DIR/points.csv, DIR/figures/hardware_*.png and DIR/README.md. Resumable: a rerun into DIR skips "
                    "the (point, controller) units already written.")
    p.add_argument("--out", required=True, help="output directory (new, empty, or this study's own to resume)")
    p.add_argument("--quick", action="store_true", help="coarse grid (4 points, 1 seed, no MPC, 8 clairvoyant "
                                                         "QP iterations): about 3 minutes on 2 cores")
    p.add_argument("--backend", default="local", help=f"one of {', '.join(BACKENDS)} (default local: a process pool)")
    p.add_argument("--workers", type=int, default=None, help="processes (local) or CPUs (ray); default all cores")
    p.add_argument("--address", default=None, help="ray cluster address (backend ray)")
    p.add_argument("--seeds", default=None, help="held-out seeds, A-B or A,B,C (each >= 1,000,000)")
    p.add_argument("--episode-s", type=float, default=None, help="episode length [s] (default 2)")
    p.add_argument("--controllers", default=None, help=f"comma list from {', '.join(ALL_CONTROLLERS)}")
    p.add_argument("--no-tune", action="store_true", help="lqg with its default options (re-designed for each "
                                                          "point, not re-tuned: then its Wk can rise with the "
                                                          "actuator's bandwidth, docs/hardware_study.md)")
    p.add_argument("--overwrite", action="store_true", help="replace a finished study in DIR")
    p.add_argument("--no-figures", action="store_true", help="points.csv and README.md only")
    p.add_argument("--clairvoyant-everywhere", action="store_true",
                   help="the clairvoyant QPs at every point (default: the 150 m/s sizing plane only)")
    p.add_argument("--clairvoyant-seeds", type=int, default=1,
                   help="the clairvoyant on the first N of the held-out seeds (default 1: each costs 10-200 s of "
                        "CPU per point; with N = all seeds its rows compare with the references' on the same tracks)")
    p.add_argument("--clairvoyant-starts", choices=("best", "all", "passive"), default="best",
                   help="the sequential QPs' starts besides the passive run's travel-rate signs: those of the "
                        "reference with the lowest Wk on the track (best, default), of every reference (all: one "
                        "more chain of QPs each), or none (passive)")
    return p


def parse(argv=None):
    parser = build_parser()
    a = parser.parse_args(argv)
    base = QUICK if a.quick else DEFAULT
    if a.backend not in BACKENDS:
        parser.error(f"--backend: {a.backend!r} is not one of {', '.join(BACKENDS)}")
    if a.backend == "ray":
        import importlib.util

        if importlib.util.find_spec("ray") is None:
            parser.error("--backend ray needs the ray package, which is not installed (pip install ray); "
                         "use --backend local")
    if a.address and a.backend != "ray":
        parser.error("--address is for --backend ray")
    if a.clairvoyant_seeds < 1:
        parser.error(f"--clairvoyant-seeds must be >= 1, got {a.clairvoyant_seeds}")
    if a.workers is not None and a.workers < 1:
        parser.error(f"--workers must be >= 1, got {a.workers}")
    try:
        seeds = parse_seed_spec(a.seeds or base["seeds"], max_seeds=MAX_SEEDS)
    except ValueError as e:
        parser.error(f"--seeds: {e}")
    if isinstance(seeds, int):  # one seed (the study has no seed counts)
        seeds = [seeds]
    episode_s = base["episode_s"] if a.episode_s is None else a.episode_s
    if not (math.isfinite(episode_s) and 0.5 <= episode_s <= 20.0):
        parser.error(f"--episode-s must be within [0.5, 20] s, got {a.episode_s}")
    controllers = base["controllers"] if a.controllers is None else tuple(
        c.strip() for c in a.controllers.split(",") if c.strip())
    try:
        cfg = StudyConfig(seeds=tuple(seeds), episode_s=float(episode_s), controllers=tuple(controllers),
                          clairvoyant_iterations=base["iterations"], passive_grid=base["passive_grid"],
                          tune=not a.no_tune, clairvoyant_everywhere=a.clairvoyant_everywhere,
                          clairvoyant_starts=a.clairvoyant_starts, clairvoyant_seeds=a.clairvoyant_seeds)
    except ValueError as e:
        parser.error(str(e))
    return parser, a, cfg


def main(argv=None) -> int:
    parser, a, cfg = parse(argv)
    points = quick_grid() if a.quick else default_grid()
    out = Path(a.out)
    od = OutputDir(out, TOOL, overwrite=a.overwrite, resume=not a.overwrite)
    try:
        od.check()
    except OutputDirError as e:
        parser.error(str(e))
    settings = {"config": dataclasses.asdict(cfg), "grid": "quick" if a.quick else "default",
                "points": [dataclasses.asdict(p) for p in points]}
    old = out / "study.json"
    if old.is_file() and not a.overwrite:
        prev = json.loads(old.read_text())
        if {k: prev.get(k) for k in ("config", "grid")} != jsonable({k: settings[k] for k in ("config", "grid")}):
            parser.error(f"{out} holds a study with other settings ({prev.get('grid')}, {prev.get('config')}): "
                         "resume it with the same arguments, pass --overwrite, or choose another --out")
    t0 = time.perf_counter()
    with od:
        atomic_write_text(od.claim("study.json"), json.dumps(jsonable(settings), indent=1))
        units = units_of(points, cfg)
        todo = [(p, c) for p, c in units if not (out / unit_file(p, c)).is_file()]
        print(f"hardware study: {len(points)} points, {len(units)} units ({len(units) - len(todo)} already done), "
              f"backend {a.backend}", file=sys.stderr)
        results = [read_unit(out / unit_file(p, c)) for p, c in units if (p, c) not in set(todo)]

        def on_done(p: HardwarePoint, c: str, res: dict):
            rel = unit_file(p, c)
            (out / "units").mkdir(exist_ok=True)
            atomic_write_text(od.claim(rel), unit_text(res))
            results.append(json.loads(unit_text(res)))
            write_points_csv(od.claim("points.csv"), collect_rows(results, points))
            print(f"  {c} at {p.key}: {res['seconds']:.1f} s", file=sys.stderr)

        run_units(todo, cfg, a.backend, a.workers, a.address, on_done)
        rows = collect_rows(results, points)
        write_points_csv(od.claim("points.csv"), rows)
        from .answer import readme_text

        def build(d: Path):
            figs = []
            if not a.no_figures:
                from .figures import write_figures

                figs = write_figures(d / "figures", rows, results)
            (d / "README.md").write_text(readme_text(rows, results, cfg, settings["grid"], figures=figs,
                                                     elapsed_s=time.perf_counter() - t0))

        od.stage(build)
    print(f"wrote {out / 'points.csv'} and {out / 'README.md'} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    return 0
