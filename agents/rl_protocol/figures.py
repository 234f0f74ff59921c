"""The RL protocol's figures, drawn from the tables the protocol computed (never computing a score here)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from hyperloop_env.utils.plotting import pyplot

__all__ = ["plot_curves"]


def plot_curves(rows_by_method: dict[str, list[dict]], path: Path, conditions=(), seeds=(), levels=None) -> None:
    """Sample-efficiency curves: IQM score over runs against env steps, 95 % bootstrap band (rows of curves.csv);
    ``levels``: {controller: IQM score} drawn as labelled horizontal guides (passive, LQG, MPC ...)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 4.2), constrained_layout=True)
    for method, rows in rows_by_method.items():
        if not rows:
            continue
        x = [r["num_timesteps"] for r in rows]
        y = [r["iqm"] for r in rows]
        (line,) = ax.plot(x, y, marker="o", ms=3, label=f"{method} ({rows[-1]['runs']} runs)")
        lo, hi = [r["iqm_low"] for r in rows], [r["iqm_high"] for r in rows]
        ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.2, lw=0)
    ax.set_xscale("log")
    for k, (name, level) in enumerate(sorted((levels or {"passive": 0.0, "best reference": 1.0}).items(),
                                             key=lambda kv: kv[1])):
        ax.axhline(level, color="0.5", lw=0.8, ls=":")
        x, ha = (0.01, "left") if k % 2 == 0 else (0.99, "right")  # neighbours on opposite sides: no overlap
        shown = f"{level:.2f}".replace("-0.00", "0.00")  # no negative zero for passive's -0.001
        ax.text(x, level, f" {name} {shown} ", transform=ax.get_yaxis_transform(), va="bottom", ha=ha,
                fontsize=7, color="0.35")
    ax.set_xlabel("env steps")
    ax.set_ylabel("IQM score over runs (95 % CI)")
    what = ", ".join(conditions)
    ax.set_title(f"Learning curves on {what}\n({len(seeds)} in-training evaluation seeds each)", fontsize=9)
    ax.set_ylim(bottom=max(-1.05, ax.get_ylim()[0]))
    ax.legend(fontsize=8, loc="lower right")
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=150)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.unlink(tmp)
