"""Writing a benchmark's files: metrics.csv, metrics.json, the figures and report.md.

Above both :mod:`hyperloop_env.benchmark.report` (what the report says) and
:mod:`hyperloop_env.benchmark.figures` (how it is drawn), which do not import each other's writer.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from hyperloop_env.benchmark.figures import (
    episode_limits,
    plot_headline,
    plot_psds,
    plot_seed_spread,
    plot_time_responses,
)
from hyperloop_env.benchmark.report import write_markdown
from hyperloop_env.utils.io import jsonable


def write_report(out_dir, result: dict, metrics, records, curve=None, analysis=None) -> dict:
    """Draw every figure into ``out_dir/figures`` and write ``out_dir/report.md``; returns the figures' paths.

    ``result``: the benchmark's dict (``meta``, ``summary``); ``metrics`` and ``records``: the
    evaluator's per-episode metrics and records (the first seed's record of each pair suffices).
    """
    d = Path(out_dir)
    (d / "figures").mkdir(exist_ok=True)
    meta, summary = result["meta"], result["summary"]
    ref, ctrls = meta.get("reference"), meta["controllers"]
    limits = episode_limits(meta.get("env_kwargs"))
    figs: dict = {"headline": "figures/headline_wk.png"}
    plot_headline(summary, meta, d / figs["headline"], ref)
    for sc in meta["scenarios"]:
        p1, p2 = f"figures/psd_{sc}.png", f"figures/time_{sc}.png"
        plot_psds(metrics, sc, d / p1, curve, reference=ref, controllers=ctrls)
        plot_time_responses(records, sc, d / p2, limits, reference=ref, controllers=ctrls)
        figs[sc] = {"PSD vs UTACV": p1, "time response": p2}
    figs["spread"] = "figures/seed_spread.png"
    plot_seed_spread(metrics, d / figs["spread"], reference=ref, controllers=ctrls)
    extra = analysis(d) if analysis is not None else None  # writes its files into d, returns markdown
    write_markdown(d / "report.md", summary, meta, figs, ref, metrics, extra=extra)
    return figs


def write_benchmark_files(d: Path, result, metrics, records, curve, analysis=None):
    """Write ``metrics.csv``, ``metrics.json`` and the report (:func:`write_report`) of a benchmark into ``d``."""
    rows = result["rows"]
    with open(d / "metrics.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (d / "metrics.json").write_text(json.dumps(jsonable(result), indent=2))
    write_report(d, result, metrics, records, curve, analysis)
