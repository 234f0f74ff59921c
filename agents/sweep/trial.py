"""One attempt of a trial (:func:`run_trial`): ``train.py`` in a fresh Python process, into the trial's run directory.

The process starts from the bootstrap :data:`_BOOTSTRAP`, with a fixed environment; ``done.json``
is written when the run is complete. The same function runs in both backends.

A partial run directory (an attempt that failed, or a driver that was interrupted or killed)
continues from its newest complete checkpoint with ``train.py --resume``, which goes on bit for
bit as the uninterrupted run would (:mod:`agents.train.checkpoints`), when it is the same run: same
algorithm, seed and hyperparameters, and a checkpoint newer than the one an earlier attempt
already failed to continue from. Otherwise it is moved to ``failed/`` and the trial starts again."""

from __future__ import annotations

import datetime
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

from hyperloop_env.utils.io import atomic_write_text

from .plan import DONE, TrialError, TrialSpec, is_complete
from .process import stop, supervised


# The trial's process: dies with the worker that started it (Linux), so a killed worker or an interrupted
# driver leaves no orphaned trainer; then the test hook; then train.py's entry point.
_BOOTSTRAP = """\
import os, sys
try:
    import ctypes, signal
    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    if os.getppid() != int(os.environ.get("HYPERLOOP_SWEEP_PARENT_PID", os.getppid())):
        sys.exit(143)
except Exception:
    pass
if os.environ.get("HYPERLOOP_SWEEP_INJECT_FAILURE"):
    raise RuntimeError("failure injected by HYPERLOOP_SWEEP_FAIL (test hook)")
from agents.train import main
sys.exit(main(sys.argv[1:]))
"""


# --------------------------------------------------------------------------- one trial


def _move_aside(run_dir: Path, failed_dir: Path) -> Path:
    failed_dir.mkdir(parents=True, exist_ok=True)
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    dest = failed_dir / f"{run_dir.name}.{stamp}"
    k = 1
    while dest.exists():
        k += 1
        dest = failed_dir / f"{run_dir.name}.{stamp}.{k}"
    os.replace(run_dir, dest)
    return dest


def _log_tail(path: Path, lines: int = 15) -> str:
    try:
        text = path.read_text(errors="replace").splitlines()
    except OSError:
        return ""
    # the last attempt only
    starts = [i for i, line in enumerate(text) if line.startswith("=== attempt")]
    text = text[starts[-1] + 1:] if starts else text
    return "\n".join(text[-lines:])


_RESUMING = "=== resuming from the checkpoint at "
_ENDED = "=== ended: status "
#: the trainer's exit statuses of an interruption (Ctrl-C, SIGTERM), not of a failure; "timeout" too
_INTERRUPTED = {"130", "143", "-2", "-15", "timeout"}
#: the train.py flags a resumed run takes from its own directory (``--resume`` ignores them)
_RUN_OWN = {"--env": 1, "--config": 1, "--env-kwargs": 1, "--n-envs": 1, "--residual": 0}


def _failed_resume_from(log_path: Path) -> int | None:
    """The checkpoint (env steps) the newest attempt in the trial's log resumed from, if that attempt failed:
    it ended with a status that is not an interruption's. An attempt that was interrupted (or whose worker
    died, leaving no end line) does not count: resuming from the same checkpoint again is right."""
    try:
        text = log_path.read_text(errors="replace").splitlines()
    except OSError:
        return None
    starts = [i for i, line in enumerate(text) if line.startswith("=== attempt")]
    steps = status = None
    for line in text[starts[-1]:] if starts else []:
        if line.startswith(_RESUMING):
            try:
                steps = int(line[len(_RESUMING):].split()[0])
            except (IndexError, ValueError):
                return None
        elif line.startswith(_ENDED):
            status = line[len(_ENDED):].strip()
    return steps if steps is not None and status is not None and status not in _INTERRUPTED else None


def resumable_checkpoint(spec: TrialSpec, log_path: Path):
    """The checkpoint (:class:`agents.train.checkpoints.Checkpoint`) a partial run directory of ``spec`` can
    continue from, bit for bit as the uninterrupted run, or None (the trial starts again).

    None unless the directory holds train.py's record of the same run (algorithm, seed, the
    hyperparameters the trial's arguments give now, so an edited config starts the trial again, and
    the same versions of hyperloop_env, SB3, torch, gymnasium and Python), its newest checkpoint is
    whole (marked, with its trainer state, VecNormalize statistics and replay buffer as the run needs
    them) and newer than the one an earlier attempt failed to continue from."""
    from ..config import normalize_kwargs
    from ..train.checkpoints import scan
    from ..train.cli import build_parser
    from ..train.prepare import resolve_new_run
    from ..train.rundir import new_format, read_run, versions

    run_dir = spec.run_dir
    try:
        algo, env_id, seed, hp = read_run(run_dir)
        recorded = json.loads((run_dir / "run.json").read_text()).get("versions")
        found = scan(run_dir / "checkpoints", new_format(run_dir))
        args = build_parser().parse_args([*spec.train_args, "--algo", spec.algo, "--seed", str(spec.seed)])
        now = resolve_new_run(args)
    except (Exception, SystemExit):  # noqa: BLE001 - anything unreadable or unparsable: start the trial again
        return None
    if (algo, seed, env_id, hp) != (spec.algo, spec.seed, now.env_id, now.hp) or recorded != versions():
        return None
    if not found.complete:
        return None
    c = found.complete[-1]
    if not c.marked or c.lost(algo in ("sac", "td3"), normalize_kwargs(hp) is not None):
        return None
    failed = _failed_resume_from(log_path)
    return c if failed is None or c.steps > failed else None


def _lock_holder(run_dir: Path) -> str | None:
    """Who holds the run directory's lock (a trainer of an earlier attempt that still runs), or None."""
    import fcntl

    from hyperloop_env.utils.outdir import LOCK_NAME

    lock = run_dir / LOCK_NAME
    if not lock.is_file():
        return None
    fd = os.open(lock, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return os.pread(fd, 4096, 0).decode(errors="replace") or "another process"
    finally:
        os.close(fd)  # closing releases a lock taken here
    return None


def _resume_args(train_args) -> list[str]:
    """The trial's shared train.py arguments without those a resumed run takes from its own directory."""
    out, it = [], iter(train_args)
    for a in it:
        if a in _RUN_OWN:
            for _ in range(_RUN_OWN[a]):
                next(it, None)
        else:
            out.append(a)
    return out


def _package_root() -> Path:
    return Path(__file__).resolve().parents[2]


def run_trial(spec: TrialSpec) -> dict:
    """Run one attempt of a trial: ``train.py`` in a fresh Python process, into ``spec.run_dir``.

    The same function runs in a Ray task and in a pool process. The trainer gets a
    fixed environment (``OMP_NUM_THREADS`` / ``MKL_NUM_THREADS`` = ``spec.threads``,
    ``NUMBA_NUM_THREADS`` = ``spec.cpus``, ``PYTHONHASHSEED=0``), so its results do
    not depend on the backend. A partial run directory (an earlier failed or
    interrupted attempt) is moved to ``failed/`` first. Returns the contents of
    ``done.json``; raises :class:`TrialError` when the run is not complete.
    """
    sweep_dir, run_dir = Path(spec.sweep_dir), spec.run_dir
    if is_complete(run_dir):  # e.g. a resubmission after the driver lost the worker that had finished it
        return json.loads((run_dir / DONE).read_text())
    (sweep_dir / "logs").mkdir(parents=True, exist_ok=True)
    log_path = sweep_dir / "logs" / f"{spec.name}.log"
    if run_dir.exists() and (holder := _lock_holder(run_dir)):
        raise TrialError(f"{spec.name}: {run_dir} is still being written by {holder}: neither resumed nor moved")
    ckpt = resumable_checkpoint(spec, log_path) if run_dir.exists() else None
    resume_from = None if ckpt is None else ckpt.steps
    if run_dir.exists() and ckpt is None:
        _move_aside(run_dir, sweep_dir / "failed")
    root = _package_root()
    if ckpt is None:
        argv = [*spec.train_args, "--algo", spec.algo, "--seed", str(spec.seed), "--out", str(run_dir.parent),
                "--name", spec.name]
    else:  # that checkpoint exactly, not whatever is newest when train.py looks
        argv = [*_resume_args(spec.train_args), "--algo", spec.algo, "--resume", str(ckpt.model)]
    env = dict(os.environ)
    env.pop("HYPERLOOP_SWEEP_INJECT_FAILURE", None)
    env.update(OMP_NUM_THREADS=str(spec.threads), MKL_NUM_THREADS=str(spec.threads),
               NUMBA_NUM_THREADS=str(spec.cpus), PYTHONHASHSEED="0", MPLBACKEND="Agg",
               HYPERLOOP_SWEEP_PARENT_PID=str(os.getpid()),
               PYTHONPATH=os.pathsep.join([str(root), *filter(None, [env.get("PYTHONPATH")])]))
    if spec.inject_failure:
        env["HYPERLOOP_SWEEP_INJECT_FAILURE"] = "1"
    host = socket.gethostname()
    started = datetime.datetime.now().isoformat(timespec="seconds")
    t0 = time.perf_counter()
    with open(log_path, "a") as log:
        log.write(f"=== attempt {spec.attempt} of {spec.name} on {host}, pid {os.getpid()}, {started}\n"
                  + (f"{_RESUMING}{resume_from} steps\n" if resume_from is not None else "")
                  + f"=== train.py {' '.join(argv)}\n")
        log.flush()
        proc = subprocess.Popen([sys.executable, "-c", _BOOTSTRAP, *argv], cwd=root, env=env,
                                stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT)
        ended = "interrupted"
        with supervised(proc):
            try:
                rc = proc.wait(timeout=spec.timeout_s)
                ended = str(rc)
            except subprocess.TimeoutExpired:
                stop(proc)
                ended = "timeout"
                raise TrialError(f"{spec.name}: stopped after the trial timeout of {spec.timeout_s:g} s "
                                 f"(log: {log_path})") from None
            finally:
                stop(proc)  # an interrupted or cancelled worker takes its trainer with it
                log.write(f"{_ENDED}{ended}\n")
    elapsed = time.perf_counter() - t0
    if rc != 0:
        raise TrialError(f"{spec.name}: train.py exited with status {rc} after {elapsed:.0f} s "
                         f"(log: {log_path}):\n{_log_tail(log_path)}")
    needed = ["run.json", "model.zip"] + ([] if "--no-benchmark" in spec.train_args else ["metrics.json"])
    missing = [f for f in needed if not (run_dir / f).is_file()]
    if missing:
        raise TrialError(f"{spec.name}: train.py exited 0 but {run_dir} lacks {', '.join(missing)} (log: {log_path})")
    done = {"algo": spec.algo, "seed": spec.seed, "attempt": spec.attempt, "host": host, "started": started,
            "elapsed_s": elapsed, "log": str(log_path.relative_to(sweep_dir)),
            "resumed_from": resume_from}  # elapsed_s is this attempt's: from resumed_from (env steps) on
    atomic_write_text(run_dir / DONE, json.dumps(done, indent=2))
    return done
