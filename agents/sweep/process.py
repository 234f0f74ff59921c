"""The trainer processes of sweeps and tuning studies: they die with whoever started them, and stop cleanly.

One launcher's worth of process handling, shared by the sweep (:mod:`agents.sweep.trial`,
:mod:`agents.sweep.backends`) and the RL protocol's tuner (:mod:`agents.rl_protocol.tuning`):

* :func:`die_with_parent`: ``PR_SET_PDEATHSIG`` (Linux), so that a child gets SIGTERM when its parent
  dies, however it dies (``kill -9`` included); a ``preexec_fn``; :func:`init_pool_worker`, a pool's
  ``initializer``, adds a SIGTERM that stops the worker's trainers (:func:`supervised`) before it exits.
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
import time

__all__ = ["die_with_parent", "init_pool_worker", "supervised", "stop", "sigterm_as_interrupt", "GRACE_S"]

_PR_SET_PDEATHSIG = 1


def _find_prctl():
    # looked up once, in the parent: a preexec_fn runs between fork and exec, where a dlopen may deadlock
    try:
        import ctypes

        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        return None


_prctl = _find_prctl()


def die_with_parent(parent_pid: int | None = None) -> None:
    """In a child process (a ``preexec_fn`` before exec, or a pool process's initializer): SIGTERM when the
    parent dies. With ``parent_pid``, a child whose parent already died before the call exits at once. Does
    nothing where ``prctl`` is missing (not Linux); the parent's own clean-up (:func:`stop`) still applies.

    Linux sends the signal when the *thread* that started the child ends: start children from a thread that
    lives as long as the parent (a ``ProcessPoolExecutor`` starts them in ``submit``, on the caller's thread,
    unless ``max_tasks_per_child`` is set)."""
    if _prctl is None:  # pragma: no cover - not Linux
        return
    _prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    if parent_pid is not None and os.getppid() != parent_pid:
        os._exit(143)  # the parent died between the fork and the prctl: nobody would stop this process


#: the trainers this process started and has not reaped (:func:`supervised`), by pid
_TRAINERS: dict = {}
#: seconds a trainer gets to checkpoint and exit on the way out (train.py finishes its iteration first)
GRACE_S = 15.0


@contextlib.contextmanager
def supervised(proc: subprocess.Popen):
    """While the block runs, a SIGTERM to this pool process (:func:`init_pool_worker`) stops ``proc`` too."""
    _TRAINERS[proc.pid] = proc
    try:
        yield proc
    finally:
        _TRAINERS.pop(proc.pid, None)


def _stop_trainers_and_exit(signum, frame):
    # Not an exception: concurrent.futures' worker loop catches BaseException (SystemExit included) and waits
    # for its next task, so a raise would leave the pool process alive beside a dead driver. Plain pids and
    # waitpid, not Popen's methods: the main thread may hold the Popen's wait lock inside proc.wait().
    pending = set(_TRAINERS)
    for pid in pending:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + GRACE_S
    while pending and time.monotonic() < deadline:
        for pid in list(pending):
            try:
                if os.waitpid(pid, os.WNOHANG)[0]:
                    pending.discard(pid)
            except ChildProcessError:
                pending.discard(pid)
        time.sleep(0.05)
    for pid in pending:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    os._exit(128 + signum)


def init_pool_worker(parent_pid: int) -> None:
    """A pool process's initializer: it dies with the driver (:func:`die_with_parent`), and on SIGTERM (from
    the driver's clean-up or the driver's death) it first stops the trainers it runs (:func:`supervised`)
    and waits up to :data:`GRACE_S` for their checkpoints, instead of leaving them writing."""
    die_with_parent(parent_pid)
    signal.signal(signal.SIGTERM, _stop_trainers_and_exit)


def stop(proc: subprocess.Popen, grace_s: float = GRACE_S) -> None:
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
