"""The trainer processes of sweeps and tuning studies: they die with whoever started them, and stop cleanly.

One launcher's worth of process handling, shared by the sweep (:mod:`agents.sweep.trial`,
:mod:`agents.sweep.backends`) and the RL protocol's tuner (:mod:`agents.rl_protocol.tuning`):

* :func:`die_with_parent`: ``PR_SET_PDEATHSIG`` (Linux), so that a child gets SIGTERM when its parent
  dies, however it dies (``kill -9`` included); a ``preexec_fn`` or a pool's ``initializer``.
* :func:`stop`: SIGTERM, a grace period (train.py checkpoints and exits), then SIGKILL.
* :func:`sigterm_as_interrupt`: a scheduler's or ``kill``'s SIGTERM raises KeyboardInterrupt in the
  main thread, so a driver stops as on Ctrl-C (its trials stopped, the finished ones kept).

Written by hand: the standard library has none of the three (``subprocess`` and ``multiprocessing``
leave a child running when its parent is killed)."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import threading

__all__ = ["die_with_parent", "stop", "sigterm_as_interrupt"]

_PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int | None = None) -> None:
    """In a child process (a ``preexec_fn`` before exec, or a pool process's initializer): SIGTERM when the
    parent dies. With ``parent_pid``, a child whose parent already died before the call exits at once. Does
    nothing where ``prctl`` is missing (not Linux); the parent's own clean-up (:func:`stop`) still applies."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        return
    if parent_pid is not None and os.getppid() != parent_pid:
        os._exit(143)  # the parent died between the fork and the prctl: nobody would stop this process


def stop(proc: subprocess.Popen, grace_s: float = 15.0) -> None:
    """Stop ``proc`` if it still runs: SIGTERM, up to ``grace_s`` seconds, then SIGKILL; reaps it."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


@contextlib.contextmanager
def sigterm_as_interrupt():
    """Within the block, SIGTERM raises KeyboardInterrupt (main thread only; elsewhere the block runs as is).
    The previous handler comes back on the way out."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
