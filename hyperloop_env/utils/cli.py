"""Argument types shared by the command lines (``python -m hyperloop_env.benchmark``, ``train.py``, sweeps)."""

from __future__ import annotations

import argparse

__all__ = ["positive_int", "bounded_int"]


def positive_int(text: str) -> int:
    """An integer >= 1 (``1e6`` is read as 1000000); otherwise argparse's error naming the value."""
    try:
        f = float(text) if "e" in text.lower() else None
        v = int(text) if f is None else int(f)
    except (ValueError, OverflowError):  # not a number, or 1e400
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if (f is not None and f != v) or v < 1:  # 2.5e0 is not an integer: refused, not truncated to 2
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return v


def bounded_int(flag: str, limit: int, what: str = ""):
    """An argparse type: :func:`positive_int` at most ``limit`` (a documented ceiling), checked before any work.

    The message names the flag, the value and the limit (``what`` says what the limit protects).
    """

    def parse(text: str) -> int:
        v = positive_int(text)
        if v > limit:
            raise argparse.ArgumentTypeError(f"{flag} {text} is more than the limit of {limit:,}"
                                             + (f" ({what})" if what else ""))
        return v

    parse.__name__ = f"int <= {limit}"
    return parse
