"""``python -m hyperloop_env.reproduce``: the command line over :func:`.build_report` and :func:`.write_report`."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Sequence

from hyperloop_env.reproduce.base import ReproConfig
from hyperloop_env.reproduce.sections import SECTIONS
from hyperloop_env.reproduce.writer import build_report, write_report
from hyperloop_env.utils.outdir import HELP_TEXT, OutputDir, OutputDirError

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m hyperloop_env.reproduce",
        description="Reproduce the paper's passive and controlled results: paper.json, PNG figures and README.md.",
    )
    parser.add_argument("--out", default="reproduction", help="output directory. " + HELP_TEXT)
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the files a previous run listed in --out's manifest (never other files)")
    parser.add_argument("--dpi", type=int, default=120, help="figure resolution [dots per inch]")
    parser.add_argument("--only", action="append", choices=[s.name for s in SECTIONS], metavar="SECTION",
                        help="compute only this section (repeatable); default: all of "
                             + ", ".join(s.name for s in SECTIONS))
    args = parser.parse_args(argv)
    if args.dpi <= 0:
        parser.error(f"--dpi must be > 0, got {args.dpi}")
    sections = [s for s in SECTIONS if args.only is None or s.name in args.only]
    t0 = time.perf_counter()
    try:
        with OutputDir(Path(args.out).absolute(), "reproduce", overwrite=args.overwrite) as od:  # checked first
            report = build_report(ReproConfig(), sections)
            out = write_report(report, od, dpi=args.dpi)
    except OutputDirError as e:
        print(f"reproduce: error: {e}", file=sys.stderr)
        return 2
    n_fig = sum(len(s.figures) for s in sections)
    print(f"wrote {out} (paper.json, README.md, {n_fig} figures) in {time.perf_counter() - t0:.1f} s")
    return 0
