"""Argument types shared by the command lines (``python -m hyperloop_env.benchmark``, ``train.py``, sweeps)."""

from __future__ import annotations

import argparse

__all__ = ["positive_int"]


def positive_int(text: str) -> int:
    """An integer >= 1 (``1e6`` is read as 1000000); otherwise argparse's error naming the value."""
    try:
        v = int(float(text)) if "e" in text.lower() else int(text)
    except (ValueError, OverflowError):
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return v
