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

__all__ = ["main", "DPI_RANGE"]

#: the figure resolutions accepted [dots per inch] (a figure's pixels grow with its square)
DPI_RANGE = (50, 600)


def _dpi(text: str) -> int:
    lo, hi = DPI_RANGE
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--dpi must be an integer in [{lo}, {hi}], got {text!r}") from None
    if not lo <= v <= hi:
        raise argparse.ArgumentTypeError(f"--dpi {text} is outside the accepted range [{lo}, {hi}] dots per inch")
    return v


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m hyperloop_env.reproduce",
        description="Reproduce the paper's passive and controlled results: paper.json, PNG figures and README.md.",
    )
    parser.add_argument("--out", default="reproduction", help="output directory. " + HELP_TEXT)
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the files a previous run listed in --out's manifest (never other files)")
    parser.add_argument("--dpi", type=_dpi, default=120,
                        help=f"figure resolution [dots per inch], {DPI_RANGE[0]} to {DPI_RANGE[1]} (default 120)")
    parser.add_argument("--only", action="append", choices=[s.name for s in SECTIONS], metavar="SECTION",
                        help="compute only this section (repeatable); default: all of "
                             + ", ".join(s.name for s in SECTIONS))
    args = parser.parse_args(argv)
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
