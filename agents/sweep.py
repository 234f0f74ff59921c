"""Seed and algorithm sweeps of ``train.py`` on Ray or a local process pool, with one aggregated report.

::

    python -m agents.sweep --algo sac,ppo --seeds 0-9 --backend ray [--address auto|HOST:PORT]
        [--cpus-per-trial N] [--max-retries 1] --out DIR --name SWEEP
        [--env ID --timesteps N --config PATH --n-envs N --eval-seeds S --scenarios A,B --no-benchmark]

(``train.py`` hands its command line here when it holds a sweep flag: see
:func:`is_sweep_argv` and :func:`dispatch`.) Every (algo, seed) is one trial: one
``train.py`` run, in a fresh Python process, into ``DIR/SWEEP/runs/<algo>_seed<k>/``.
The trials run as Ray tasks (``--backend ray``: ``ray.init(address=...)``, or a local
Ray instance of ``--num-cpus`` CPUs) or in a ``ProcessPoolExecutor`` (``--backend
local``); both run the same :func:`run_trial`, so for the same seeds they give the
same runs, bit for bit. ``DIR/SWEEP/``::

    runs/<algo>_seed<k>/   train.py's run directory, plus done.json once the trial succeeded
    logs/<algo>_seed<k>.log  the trial's output, every attempt appended
    failed/                the partial run directories of failed or interrupted attempts
    sweep_args.json        the training arguments shared by the trials (a re-run must match them)
    sweep.json, report.md, figures/
                           the aggregate: per algorithm and scenario, mean, 95 % CI and IQM
                           across training seeds; learning curves across seeds; the
                           classical baselines on the same evaluation seeds

Faults: a trial that fails (non-zero exit, crash of its worker, ``--trial-timeout``)
is submitted again up to ``--max-retries`` times, then reported as failed in
sweep.json and report.md; the other trials go on. Re-running the same command skips
the trials whose run directory holds ``done.json``; interrupting the driver (Ctrl-C)
stops the running trials and keeps the finished ones, so a re-run continues. A
partial run directory is moved to ``failed/`` and its trial starts from scratch (a
resumed SB3 run is not bit-identical to an uninterrupted one).

Test hook: ``HYPERLOOP_SWEEP_FAIL="ppo:1,sac:0:1"`` (in the driver's environment)
makes the trial ppo/seed 1 fail on every attempt and sac/seed 0 on its first one,
in the trial's own process before training, so the retry path can be tested.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import math
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["main", "build_parser", "dispatch", "is_sweep_argv", "TrialSpec", "TrialError", "run_trial",
           "aggregate", "write_report", "FAIL_ENV"]

FAIL_ENV = "HYPERLOOP_SWEEP_FAIL"
DONE = "done.json"
EXIT_INTERRUPTED = 130
REFERENCE = "lead_pd"

#: (metric, label, display scale) of the aggregate tables: the rows of each run's metrics.json
KEY_METRICS = (
    ("wk_rms_m_s2", "Wk RMS [m/s²]", 1.0),
    ("rms_body_acc_m_s2", "RMS acc [m/s²]", 1.0),
    ("utacv_worst_ratio", "UTACV worst ratio", 1.0),
    ("max_suspension_travel_m", "max travel [mm]", 1e3),
    ("mean_actuator_power_W", "mean power [kW]", 1e-3),
    ("total_reward", "episode reward", 1.0),
)

#: learning-curve tags: evaluations.csv columns (TensorBoard eval/* as a fallback), and SB3's training return
CURVES = (
    ("eval/wk_rms_m_s2", "in-training evaluation: Wk RMS [m/s²]"),
    ("eval/mean_reward", "in-training evaluation: episode reward"),
    ("rollout/ep_rew_mean", "training episodes: mean return (SB3)"),
)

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


class CLIError(Exception):
    """A user error: printed argparse-style, exit status 2."""


class TrialError(Exception):
    """A trial that did not produce a complete run (its message holds the end of the trial's log)."""


# --------------------------------------------------------------------------- dispatch from train.py


_SWEEP_ONLY = ("--seeds", "--backend", "--address", "--cpus-per-trial", "--max-retries", "--num-cpus",
               "--trial-timeout")


def is_sweep_argv(argv) -> bool:
    """True when a ``train.py`` command line asks for a sweep.

    A sweep flag (``--seeds``, ``--backend``, ``--address``, ``--cpus-per-trial``,
    ``--max-retries``, ``--num-cpus``, ``--trial-timeout``) or several algorithms
    (``--algo sac,ppo``).
    """
    argv = [str(a) for a in (argv or [])]
    for i, a in enumerate(argv):
        flag = a.split("=", 1)[0]
        if flag in _SWEEP_ONLY:
            return True
        if flag == "--algo":
            value = a.split("=", 1)[1] if "=" in a else (argv[i + 1] if i + 1 < len(argv) else "")
            if "," in value:
                return True
    return False


def dispatch(argv=None) -> int:
    """``train.py``'s entry point: a sweep (:func:`main`) or one run (:func:`agents.train.main`)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if is_sweep_argv(argv):
        return main(argv)
    from .train import main as train_main

    return train_main(argv)


# --------------------------------------------------------------------------- arguments


def _parse_algos(text: str) -> list[str]:
    from .config import ALGOS

    algos = list(dict.fromkeys(a.strip().lower() for a in text.split(",") if a.strip()))
    bad = [a for a in algos if a not in ALGOS]
    if bad or not algos:
        raise argparse.ArgumentTypeError(f"unknown algorithm(s) {bad or text!r}; choose from {', '.join(ALGOS)}")
    return algos


def _parse_train_seeds(text: str) -> list[int]:
    """``N`` (seeds 0..N-1), ``A-B`` or ``A,B,C``; all in [0, 1_000_000)."""
    from hyperloop_env.evaluation import parse_seed_spec

    from .config import EVAL_SEED_BASE

    try:
        spec = parse_seed_spec(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected N (seeds 0..N-1), A-B or A,B,C, got {text!r}") from None
    seeds = spec if isinstance(spec, list) else list(range(spec))
    seeds = list(dict.fromkeys(seeds))
    bad = [s for s in seeds if not 0 <= s < EVAL_SEED_BASE]
    if bad or not seeds:
        raise argparse.ArgumentTypeError(f"training seeds must be in [0, {EVAL_SEED_BASE}), got {bad or text!r}")
    return seeds


def _count(minimum: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {text!r}") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {text!r}")
        return v

    return parse


def _seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="train.py (sweep)", allow_abbrev=False,  # --seed must not pass for --seeds
        description="Train every (algo, seed) of a sweep as one train.py run, on Ray or a local process pool, "
                    "then aggregate the runs into one report (DIR/SWEEP/sweep.json, report.md, figures/).",
    )
    g = p.add_argument_group("sweep")
    g.add_argument("--algo", type=_parse_algos, default=["sac"], help="comma-separated algorithms (default sac)")
    g.add_argument("--seeds", type=_parse_train_seeds, default=[0],
                   help="training seeds: N (0..N-1), A-B or A,B,C (default 0)")
    g.add_argument("--backend", choices=("local", "ray"), default=None,
                   help="local: a process pool on this machine (the default); ray: Ray tasks (the default "
                        "with --address)")
    g.add_argument("--address", default=None,
                   help="Ray cluster to join (auto, HOST:PORT, ray://HOST:10001); default: start a local instance")
    g.add_argument("--num-cpus", type=_count(1), default=None,
                   help="CPUs of the local pool or local Ray instance (default: all of this machine's)")
    g.add_argument("--cpus-per-trial", type=_count(1), default=1,
                   help="CPUs reserved by each trial (default 1); trials at once = CPUs // this")
    g.add_argument("--max-retries", type=_count(0), default=1, help="attempts after a failure (default 1)")
    g.add_argument("--trial-timeout", type=_seconds, default=None, metavar="S",
                   help="stop (and count as failed) an attempt running longer than S seconds")
    g.add_argument("--out", default="runs", help="parent folder of the sweep (default runs/)")
    g.add_argument("--name", default=None, help="sweep name (default sweep_<algos>_<env>)")
    t = p.add_argument_group("passed to every train.py run (see python train.py --help)")
    t.add_argument("--env", default=None, help="env id")
    t.add_argument("--timesteps", default=None, help="total env steps of each run")
    t.add_argument("--config", default=None, metavar="PATH", help="YAML overriding the default hyperparameters")
    t.add_argument("--n-envs", default=None, help="parallel envs of each run")
    t.add_argument("--residual", action="store_true", help="residual agents on lead_pd")
    t.add_argument("--eval-seeds", default=None, help="final benchmark seeds (the same for every run)")
    t.add_argument("--scenarios", default=None, help="final benchmark scenarios, comma-separated")
    t.add_argument("--no-benchmark", action="store_true", help="skip each run's final benchmark")
    t.add_argument("--threads", type=_count(1), default=1,
                   help="torch threads of each run (default 1; fixed, so that results do not depend on the "
                        "CPUs a trial gets)")
    t.add_argument("--device", default="cpu")
    t.add_argument("--no-progress", action="store_true", help="accepted for train.py's sake; trials never show "
                                                               "progress bars")
    return p


def _train_args(args, env_id: str) -> list[str]:
    """The train.py arguments every trial shares (the trial adds --algo, --seed, --out, --name)."""
    out = ["--no-progress", "--env", env_id, "--threads", str(args.threads), "--device", args.device]
    if args.timesteps is not None:
        out += ["--timesteps", str(args.timesteps)]
    if args.config is not None:
        out += ["--config", str(Path(args.config).resolve())]
    if args.n_envs is not None:
        out += ["--n-envs", str(args.n_envs)]
    if args.residual:
        out.append("--residual")
    if args.eval_seeds is not None:
        out += ["--eval-seeds", str(args.eval_seeds)]
    if args.scenarios is not None:
        out += ["--scenarios", str(args.scenarios)]
    if args.no_benchmark:
        out.append("--no-benchmark")
    return out


def _check_train_args(train_args: list[str], algos: list[str]):
    """Parse each trial's command line with train.py's own parser, and load its hyperparameters, here and now:
    a typo fails once, not once per trial and attempt."""
    from . import config as cfg
    from . import train

    tp = train.build_parser()

    def error(message):
        raise CLIError(f"train.py argument: {message}")

    tp.error = error
    for algo in algos:
        a = tp.parse_args([*train_args, "--algo", algo, "--seed", "0"])
        try:
            cfg.load_hyperparams(algo, a.env, a.config, train.cli_overrides(a))
        except (ValueError, FileNotFoundError) as e:
            raise CLIError(f"{algo} config: {e}") from None


def _fail_spec(text: str | None) -> dict[tuple[str, int], float]:
    """``HYPERLOOP_SWEEP_FAIL``: ``algo:seed[:attempts]`` entries, comma-separated -> failing attempts."""
    out = {}
    for item in (text or "").split(","):
        if not item.strip():
            continue
        parts = item.strip().split(":")
        try:
            algo, seed = parts[0].lower(), int(parts[1])
            n = int(parts[2]) if len(parts) > 2 else math.inf
        except (IndexError, ValueError):
            raise CLIError(f"{FAIL_ENV}: expected algo:seed[:attempts] entries, got {item!r}") from None
        out[(algo, seed)] = n
    return out


# --------------------------------------------------------------------------- one trial


@dataclasses.dataclass(frozen=True)
class TrialSpec:
    """One (algo, seed) attempt, as sent to a worker (plain data: picklable)."""

    algo: str
    seed: int
    sweep_dir: str
    train_args: tuple
    threads: int = 1
    cpus: int = 1
    attempt: int = 1
    timeout_s: float | None = None
    inject_failure: bool = False

    @property
    def name(self) -> str:
        return trial_name(self.algo, self.seed)

    @property
    def run_dir(self) -> Path:
        return Path(self.sweep_dir) / "runs" / self.name


def trial_name(algo: str, seed: int) -> str:
    return f"{algo}_seed{seed}"


def is_complete(run_dir: Path) -> bool:
    """A trial's run directory is complete once :func:`run_trial` wrote ``done.json`` into it (its last step)."""
    return (Path(run_dir) / DONE).is_file()


def _atomic_write(path: Path, text: str):
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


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


def _stop(proc: subprocess.Popen):
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _package_root() -> Path:
    return Path(__file__).resolve().parent.parent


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
    if run_dir.exists():
        _move_aside(run_dir, sweep_dir / "failed")
    (sweep_dir / "logs").mkdir(parents=True, exist_ok=True)
    log_path = sweep_dir / "logs" / f"{spec.name}.log"
    root = _package_root()
    argv = [*spec.train_args, "--algo", spec.algo, "--seed", str(spec.seed), "--out", str(run_dir.parent),
            "--name", spec.name]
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
                  f"=== train.py {' '.join(argv)}\n")
        log.flush()
        proc = subprocess.Popen([sys.executable, "-c", _BOOTSTRAP, *argv], cwd=root, env=env,
                                stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT)
        try:
            rc = proc.wait(timeout=spec.timeout_s)
        except subprocess.TimeoutExpired:
            _stop(proc)
            raise TrialError(f"{spec.name}: stopped after the trial timeout of {spec.timeout_s:g} s "
                             f"(log: {log_path})") from None
        finally:
            _stop(proc)  # an interrupted or cancelled worker takes its trainer with it
    elapsed = time.perf_counter() - t0
    if rc != 0:
        raise TrialError(f"{spec.name}: train.py exited with status {rc} after {elapsed:.0f} s "
                         f"(log: {log_path}):\n{_log_tail(log_path)}")
    needed = ["run.json", "model.zip"] + ([] if "--no-benchmark" in spec.train_args else ["metrics.json"])
    missing = [f for f in needed if not (run_dir / f).is_file()]
    if missing:
        raise TrialError(f"{spec.name}: train.py exited 0 but {run_dir} lacks {', '.join(missing)} (log: {log_path})")
    done = {"algo": spec.algo, "seed": spec.seed, "attempt": spec.attempt, "host": host, "started": started,
            "elapsed_s": elapsed, "log": str(log_path.relative_to(sweep_dir))}
    _atomic_write(run_dir / DONE, json.dumps(done, indent=2))
    return done


# --------------------------------------------------------------------------- backends


def _trial_function():
    # by reference to the module, also when this file runs as __main__ (workers import agents.sweep)
    import importlib

    return importlib.import_module("agents.sweep").run_trial


class LocalBackend:
    """Trials in a ``ProcessPoolExecutor`` of ``slots`` processes (spawned: no state shared with the driver)."""

    name = "local"

    def __init__(self, slots: int):
        self.slots = int(slots)
        self._fn = _trial_function()
        self._pool = None

    def _ensure_pool(self):
        from concurrent.futures import ProcessPoolExecutor
        import multiprocessing

        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.slots, mp_context=multiprocessing.get_context("spawn"))
        return self._pool

    def submit(self, spec: TrialSpec):
        from concurrent.futures.process import BrokenProcessPool

        try:
            return self._ensure_pool().submit(self._fn, spec)
        except BrokenProcessPool:  # a pool process died: a fresh pool for the remaining attempts
            self._pool = None
            return self._ensure_pool().submit(self._fn, spec)

    def wait_any(self, handles) -> list:
        from concurrent.futures import FIRST_COMPLETED, wait

        done, _ = wait(handles, return_when=FIRST_COMPLETED)
        return list(done)

    def result(self, handle):
        return handle.result()

    def close(self, cancel: bool = False):
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if cancel:
            procs = list(getattr(pool, "_processes", {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for p in procs:  # their trainers follow them (PR_SET_PDEATHSIG, and _stop on the way out)
                if p.is_alive():
                    p.terminate()
            for p in procs:
                p.join(timeout=30)
        else:
            pool.shutdown(wait=True)


class RayBackend:
    """Trials as Ray tasks of ``cpus_per_trial`` CPUs each.

    Retries are the driver's (Ray's own ``max_retries`` is 0), as in the local
    backend, so that every attempt is logged with its error and the attempt number
    is known to the trial.
    """

    name = "ray"

    def __init__(self, address: str | None, num_cpus: int | None, cpus_per_trial: int):
        import ray

        self.ray = ray
        self.started = not ray.is_initialized()
        if address:
            ray.init(address=address, ignore_reinit_error=True)
        else:
            ray.init(num_cpus=num_cpus, include_dashboard=False, ignore_reinit_error=True)
        cpus = ray.cluster_resources().get("CPU", 0)
        if cpus < cpus_per_trial:  # an infeasible task would wait for ever
            msg = f"--cpus-per-trial {cpus_per_trial} but the Ray cluster has {cpus:g} CPUs"
            if not address:
                self.close()
                raise CLIError(msg)
            print(f"warning: {msg}; the trials wait until nodes join", file=sys.stderr, flush=True)
        self._task = ray.remote(_trial_function()).options(num_cpus=cpus_per_trial, max_retries=0,
                                                           retry_exceptions=False)

    def submit(self, spec: TrialSpec):
        return self._task.remote(spec)

    def wait_any(self, handles) -> list:
        ready, _ = self.ray.wait(list(handles), num_returns=1)
        return ready

    def result(self, handle):
        return self.ray.get(handle)

    def close(self, cancel: bool = False, handles=()):
        if cancel:
            for h in handles:
                try:
                    self.ray.cancel(h, force=True)
                except Exception:  # noqa: BLE001 - already finished or gone
                    pass
        if self.started:
            self.ray.shutdown()


def _describe(exc: BaseException) -> str:
    cause = getattr(exc, "cause", None)  # a RayTaskError wraps the trial's own exception
    if isinstance(cause, BaseException):
        exc = cause
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _execute(backend, specs: list[TrialSpec], max_retries: int, fail: dict, outcomes: dict, log=print):
    """Run ``specs`` to success or ``1 + max_retries`` failed attempts each; fills ``outcomes[name]``."""
    pending = {}
    total = len(specs)
    finished = 0

    def submit(spec):
        n_fail = fail.get((spec.algo, spec.seed), 0)
        spec = dataclasses.replace(spec, inject_failure=spec.attempt <= n_fail)
        pending[backend.submit(spec)] = spec

    for spec in specs:
        submit(spec)
    try:
        while pending:
            for handle in backend.wait_any(list(pending)):
                spec = pending.pop(handle)
                out = outcomes[spec.name]
                out["attempts"] = spec.attempt
                try:
                    done = backend.result(handle)
                except Exception as e:  # noqa: BLE001 - any failure of one trial must not stop the sweep
                    out["errors"].append(_describe(e))
                    first = out["errors"][-1].splitlines()[0]
                    if spec.attempt <= max_retries:
                        log(f"  {spec.name}: attempt {spec.attempt} failed ({first}); retrying", flush=True)
                        submit(dataclasses.replace(spec, attempt=spec.attempt + 1))
                        continue
                    out["status"] = "failed"
                    finished += 1
                    log(f"[{finished}/{total}] {spec.name}: FAILED after {spec.attempt} attempt(s): {first}",
                        flush=True)
                else:
                    out.update(status="done", elapsed_s=done.get("elapsed_s"), host=done.get("host"))
                    finished += 1
                    log(f"[{finished}/{total}] {spec.name}: done in {done.get('elapsed_s', 0):.0f} s "
                        f"(attempt {spec.attempt})", flush=True)
    except BaseException:
        if isinstance(backend, RayBackend):
            backend.close(cancel=True, handles=list(pending))
        else:
            backend.close(cancel=True)
        raise
    backend.close()


# --------------------------------------------------------------------------- aggregation (data)


def _read_json(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def _stat(values) -> dict:
    """mean, 95 % CI half width (Student t) and IQM of ``values``; None (JSON null) marks a missing value."""
    from hyperloop_env import stats

    vals = [math.nan if v is None else float(v) for v in values]
    mean, half = stats.mean_ci(vals) if vals else (math.nan, math.nan)
    iqm = stats.interquartile_mean(vals) if vals else math.nan
    return {"mean": mean, "ci95": half, "iqm": iqm, "n": len(vals)}


def _agent_name(run_dir: Path, metrics: dict) -> str | None:
    meta = _read_json(run_dir / "run.json") or {}
    if meta.get("algo"):
        return meta["algo"] + ("_residual" if meta.get("residual") else "")
    ctrls = metrics.get("meta", {}).get("controllers") or []
    return ctrls[0] if ctrls else None


def _eval_set(run_dir: Path) -> tuple[list[str], list[int]] | None:
    """(scenarios, seeds) of a run's in-training evaluation (its config.yml)."""
    import yaml

    from . import config as cfg

    try:
        data = yaml.safe_load((run_dir / "config.yml").read_text())
        hp = next(iter(data.values()))
        return list(hp["eval_scenarios"]), cfg.seed_list(hp["eval_seeds"])
    except (OSError, yaml.YAMLError, AttributeError, KeyError, StopIteration, TypeError, ValueError):
        return None


def _csv_curves(run_dir: Path) -> dict:
    import csv

    path = run_dir / "evaluations.csv"
    if not path.is_file():
        return {}
    by_step: dict[int, dict] = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            try:
                by_step[int(row["num_timesteps"])] = {k: float(row[k]) for k in ("wk_rms_m_s2", "mean_reward")}
            except (KeyError, TypeError, ValueError):
                continue
    steps = sorted(by_step)
    return {f"eval/{k}": (steps, [by_step[s][k] for s in steps]) for k in ("wk_rms_m_s2", "mean_reward")} \
        if steps else {}


def _tb_curves(run_dir: Path, tags) -> dict:
    """Scalars ``tags`` from a run's TensorBoard event files: {tag: (steps, values)}, last value per step."""
    files = sorted((run_dir / "tb").glob("*/events.out.tfevents.*"))
    if not files:
        return {}
    try:
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    except ImportError:
        return {}
    found: dict[str, dict[int, float]] = {}
    for f in files:
        try:
            ea = EventAccumulator(str(f), size_guidance={"scalars": 0})
            ea.Reload()
            for tag in set(tags) & set(ea.Tags().get("scalars", [])):
                for ev in ea.Scalars(tag):
                    found.setdefault(tag, {})[int(ev.step)] = float(ev.value)
        except Exception:  # noqa: BLE001 - a truncated event file (interrupted run) must not stop the report
            continue
    return {t: (sorted(d), [d[s] for s in sorted(d)]) for t, d in found.items()}


def _curve_across_seeds(per_run: list[tuple[list, list]]) -> dict:
    """Mean and 95 % CI across runs at each step (runs on the same step grid: eval_freq), or after linear
    interpolation onto a common grid over the steps all runs cover (SB3's episode-end logging)."""
    import numpy as np

    from hyperloop_env import stats

    grids = [tuple(s) for s, _ in per_run]
    if len(set(grids)) == 1:
        steps = np.array(grids[0], dtype=float)
        values = np.array([v for _, v in per_run], dtype=float)
    else:
        lo = max(s[0] for s, _ in per_run)
        hi = min(s[-1] for s, _ in per_run)
        if not hi > lo:
            return {}
        steps = np.linspace(lo, hi, 50)
        values = np.array([np.interp(steps, s, v) for s, v in per_run])
    ci = [stats.mean_ci(values[:, j]) for j in range(values.shape[1])]
    return {"steps": [int(round(s)) for s in steps], "mean": [m for m, _ in ci], "ci95": [h for _, h in ci],
            "n": int(values.shape[0])}


def aggregate(sweep_dir: Path, trials: list[dict], meta: dict) -> dict:
    """The sweep's aggregate (what sweep.json holds) from the run directories of ``trials``.

    Per algorithm and scenario the unit is the training seed: each run's metric
    is its mean over the evaluation seeds, and mean, 95 % CI and IQM are taken
    across runs. The baselines are deterministic given the evaluation seeds, so
    they come from the runs' benchmarks (every run evaluates them on the same
    tracks); their statistics are across evaluation episodes. ``vs_lead_pd``:
    per run, (agent − lead_pd) / lead_pd on the same evaluation episodes.
    """
    import numpy as np

    sweep_dir = Path(sweep_dir)
    per_run: dict[str, dict[str, dict]] = {}  # algo -> scenario -> {seed: {metric: value}}
    baselines: dict[tuple[str, str, int], dict] = {}
    mismatch = set()
    curves_raw: dict[str, dict[str, list]] = {}  # tag -> algo -> [(steps, values)]
    curve_refs: dict[str, dict[str, list]] = {}  # tag -> baseline -> [value per run]
    evaluated = {}
    for t in trials:
        if t["status"] not in ("done", "skipped"):
            continue
        run_dir = sweep_dir / t["run_dir"]
        algo = t["algo"]
        m = _read_json(run_dir / "metrics.json")
        if m:
            agent = _agent_name(run_dir, m)
            evaluated.setdefault("seeds", m.get("meta", {}).get("seeds"))
            evaluated.setdefault("scenarios", m.get("meta", {}).get("scenarios"))
            evaluated.setdefault("env_kwargs", m.get("meta", {}).get("env_kwargs"))
            rows = m.get("rows", [])
            ref = {(r["scenario"], r["seed"]): r for r in rows if r["controller"] == REFERENCE}
            by_sc: dict[str, list] = {}
            for r in rows:
                if r["controller"] == agent:
                    by_sc.setdefault(r["scenario"], []).append(r)
                else:
                    key = (r["controller"], r["scenario"], r["seed"])
                    if key in baselines and baselines[key] != r:
                        mismatch.add(r["controller"])
                    baselines.setdefault(key, r)
            for sc, rs in by_sc.items():
                entry = {k: float(np.mean([math.nan if r[k] is None else r[k] for r in rs])) for k, _, _ in KEY_METRICS}
                entry["contact_rate"] = float(np.mean([bool(r["contact"]) for r in rs]))
                pairs = [(r["wk_rms_m_s2"], ref[(sc, r["seed"])]["wk_rms_m_s2"]) for r in rs if (sc, r["seed"]) in ref]
                if pairs and len(pairs) == len(rs):
                    a, b = np.array(pairs, dtype=float).T
                    entry[f"vs_{REFERENCE}"] = float((a.mean() - b.mean()) / abs(b.mean()))
                per_run.setdefault(algo, {}).setdefault(sc, {})[t["seed"]] = entry
            es = _eval_set(run_dir)
            if es is not None:  # the baselines' value on the in-training evaluation episodes, when benchmarked
                scs, seeds = es
                for ctrl in {k[0] for k in baselines}:
                    vals = [baselines.get((ctrl, sc, s)) for sc in scs for s in seeds]
                    if all(v is not None for v in vals):
                        for tag, col in (("eval/wk_rms_m_s2", "wk_rms_m_s2"), ("eval/mean_reward", "total_reward")):
                            curve_refs.setdefault(tag, {}).setdefault(ctrl, []).append(
                                float(np.mean([v[col] for v in vals])))
        found = _csv_curves(run_dir)
        tags = [tag for tag, _ in CURVES if tag not in found]
        found.update(_tb_curves(run_dir, tags))
        for tag, (steps, values) in found.items():
            if steps:
                curves_raw.setdefault(tag, {}).setdefault(algo, []).append((steps, values))

    summary = {}
    for algo, by_sc in per_run.items():
        for sc, by_seed in by_sc.items():
            seeds = sorted(by_seed)
            e = {"n_seeds": len(seeds), "seeds": seeds}
            for k, _, _ in KEY_METRICS:
                vals = [by_seed[s][k] for s in seeds]
                e[k] = {**_stat(vals), "values": vals}
            e["contact_rate"] = _stat([by_seed[s]["contact_rate"] for s in seeds])
            rel = [by_seed[s].get(f"vs_{REFERENCE}") for s in seeds]
            if all(v is not None for v in rel):
                e[f"vs_{REFERENCE}"] = {"wk_rms_relative": {**_stat(rel), "values": rel}}
            summary.setdefault(algo, {})[sc] = e
    base_summary = {}
    for ctrl in dict.fromkeys(k[0] for k in baselines):
        for sc in dict.fromkeys(k[1] for k in baselines if k[0] == ctrl):
            rs = [r for k, r in baselines.items() if k[0] == ctrl and k[1] == sc]
            e = {"n_episodes": len(rs), "contacts": int(sum(bool(r["contact"]) for r in rs))}
            for k, _, _ in KEY_METRICS:
                e[k] = _stat([r[k] for r in rs])
            base_summary.setdefault(ctrl, {})[sc] = e
    curves = {}
    for tag, by_algo in curves_raw.items():
        for algo, runs in by_algo.items():
            c = _curve_across_seeds(runs)
            if c:
                curves.setdefault(tag, {})[algo] = c
    curve_baselines = {tag: {c: float(np.mean(v)) for c, v in d.items()} for tag, d in curve_refs.items()}
    out_meta = {**meta, "evaluation": evaluated, "reference": REFERENCE,
                "n_complete": sum(t["status"] in ("done", "skipped") for t in trials),
                "n_failed": sum(t["status"] == "failed" for t in trials)}
    if mismatch:
        out_meta["warnings"] = [f"baseline rows differ between runs for {', '.join(sorted(mismatch))} "
                                "(runs with different env_kwargs or evaluation seeds?); the first run's are shown"]
    return {"meta": out_meta, "trials": trials, "summary": summary, "baselines": base_summary, "curves": curves,
            "curve_baselines": curve_baselines}


# --------------------------------------------------------------------------- report (figures, Markdown)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_final_metric(agg: dict, path: Path, key: str = "wk_rms_m_s2", label: str = "Wk RMS body acc. [m/s²]"):
    """Per-seed values of each algorithm (points), their mean ± 95 % CI, and the baselines' mean ± CI."""
    import numpy as np

    plt = _plt()
    scenarios = list(dict.fromkeys(sc for by_sc in agg["summary"].values() for sc in by_sc)) or \
        list(dict.fromkeys(sc for by_sc in agg["baselines"].values() for sc in by_sc))
    if not scenarios:
        return False
    names = list(agg["summary"]) + list(agg["baselines"])
    fig, axes = plt.subplots(1, len(scenarios), figsize=(max(4.0, 0.6 * len(names) + 1.5) * len(scenarios), 4.2),
                             squeeze=False)
    for ax, sc in zip(axes[0], scenarios):
        for j, name in enumerate(names):
            agent = name in agg["summary"]
            e = (agg["summary"] if agent else agg["baselines"]).get(name, {}).get(sc)
            if e is None:
                continue
            v = e[key]
            if agent:
                vals = v["values"]
                x = j + (np.linspace(-0.15, 0.15, len(vals)) if len(vals) > 1 else np.zeros(len(vals)))
                ax.scatter(x, vals, s=16, color="C0", zorder=3)
            err = v["ci95"] if math.isfinite(v["ci95"]) else 0.0
            ax.errorbar([j], [v["mean"]], yerr=[err], fmt="s" if agent else "o", color="k" if agent else "0.5",
                        capsize=4, zorder=4)
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels(names, rotation=45, ha="right", fontsize=8)
        ax.set_title(sc, fontsize=9)
        ax.grid(True, axis="y", alpha=0.3)
    axes[0][0].set_ylabel(label)
    fig.suptitle("agents: a point per training seed, mean ± 95 % CI across seeds\n"
                 "baselines: mean ± 95 % CI across evaluation episodes", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


def plot_learning_curves(agg: dict, tag: str, path: Path, label: str):
    """Mean across training seeds ± 95 % CI band of ``tag`` against env steps, per algorithm."""
    import numpy as np

    by_algo = agg["curves"].get(tag)
    if not by_algo:
        return False
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for i, (algo, c) in enumerate(by_algo.items()):
        steps = np.array(c["steps"], dtype=float)
        mean = np.array(c["mean"], dtype=float)
        ci = np.array(c["ci95"], dtype=float)
        ax.plot(steps, mean, color=f"C{i}", marker="o" if len(steps) < 20 else None, ms=3,
                label=f"{algo} (n={c['n']})")
        if np.isfinite(ci).any():
            ax.fill_between(steps, mean - ci, mean + ci, color=f"C{i}", alpha=0.2, lw=0)
    for j, (ctrl, v) in enumerate(agg.get("curve_baselines", {}).get(tag, {}).items()):
        if ctrl in ("passive", REFERENCE):
            ax.axhline(v, color="0.4", ls="--" if ctrl == "passive" else ":", lw=1, label=f"{ctrl} (same episodes)")
    ax.set_xlabel("env steps")
    ax.set_ylabel(label)
    ax.set_title("Learning curves: mean across training seeds ± 95 % CI", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


def _fmt(v: dict, scale: float = 1.0) -> str:
    m, h = v["mean"], v["ci95"]
    if m is None or not math.isfinite(m):
        return "n/a"
    m *= scale
    if h is None or not math.isfinite(h):
        return f"{m:.3g}"
    return f"{m:.3g} ± {h * scale:.2g}"


def _fmt_iqm(v: dict, scale: float = 1.0) -> str:
    x = v.get("iqm")
    return "n/a" if x is None or not math.isfinite(x) else f"{x * scale:.3g}"


def _markdown(agg: dict, figures: dict) -> str:
    meta = agg["meta"]
    ev = meta.get("evaluation") or {}
    lines = [f"# Sweep report: {meta['name']}", ""]
    seeds = meta["seeds"]
    lines.append(f"Env `{meta['env_id']}`; algorithms {', '.join(meta['algos'])}; training seeds "
                 f"{', '.join(map(str, seeds))} ({len(seeds)}); backend {meta['backend']}"
                 f"{' at ' + meta['address'] if meta.get('address') else ''}, {meta['cpus_per_trial']} CPU(s) per "
                 f"trial. train.py arguments: `{' '.join(meta['train_args'])}`.")
    lines.append("")
    if ev.get("seeds"):
        s = ev["seeds"]
        lines.append(f"Final benchmark of every run: scenarios {', '.join(ev.get('scenarios') or [])}; evaluation "
                     f"seeds {s[0]}…{s[-1]} ({len(s)}, disjoint from the training seeds); env arguments "
                     f"`{ev.get('env_kwargs')}`.")
        lines.append("")
    lines.append("Agents: each run's value is its mean over the evaluation seeds; the table gives the mean "
                 "± the half width of the 95 % confidence interval (Student t) across training seeds, and the "
                 "interquartile mean (IQM, rliable). Baselines are deterministic given the evaluation seeds: "
                 "mean ± 95 % CI across evaluation episodes. "
                 f"Δ Wk vs {REFERENCE}: per run, relative difference on the same episodes, then mean ± CI.")
    lines.append("")
    for w in meta.get("warnings", []):
        lines += [f"**Warning:** {w}", ""]
    scenarios = list(dict.fromkeys(sc for d in (agg["summary"], agg["baselines"]) for by in d.values() for sc in by))
    for sc in scenarios:
        lines += [f"## {sc}", ""]
        hdr = ("| controller | n | Wk RMS IQM [m/s²] | " + " | ".join(c[1] for c in KEY_METRICS)
               + f" | contacts | Δ Wk vs {REFERENCE} |")
        lines += [hdr, "|" + "---|" * (5 + len(KEY_METRICS))]
        for algo, by_sc in agg["summary"].items():
            e = by_sc.get(sc)
            if e is None:
                continue
            d = e.get(f"vs_{REFERENCE}", {}).get("wk_rms_relative")
            delta = "—" if d is None else (f"{100 * d['mean']:+.1f} %" + (f" ± {100 * d['ci95']:.1f}"
                                                                          if math.isfinite(d["ci95"]) else ""))
            lines.append(f"| **{algo}** | {e['n_seeds']} seeds | {_fmt_iqm(e['wk_rms_m_s2'])} | "
                         + " | ".join(_fmt(e[k], s) for k, _, s in KEY_METRICS)
                         + f" | {100 * e['contact_rate']['mean']:.0f} % | {delta} |")
        for ctrl, by_sc in agg["baselines"].items():
            e = by_sc.get(sc)
            if e is None:
                continue
            lines.append(f"| {ctrl} | {e['n_episodes']} episodes | {_fmt_iqm(e['wk_rms_m_s2'])} | "
                         + " | ".join(_fmt(e[k], s) for k, _, s in KEY_METRICS)
                         + f" | {e['contacts']}/{e['n_episodes']} | |")
        lines.append("")
    if figures.get("final"):
        lines += ["## Final Wk RMS per training seed", "", f"![final Wk RMS]({figures['final']})", ""]
    if figures.get("curves"):
        lines += ["## Learning curves", ""]
        for label, p in figures["curves"].items():
            lines += [f"![{label}]({p})", ""]
    lines += ["## Trials", "", "| trial | status | attempts | time [s] | host | note |", "|---|---|---|---|---|---|"]
    for t in agg["trials"]:
        note = (t["errors"][-1].splitlines()[0] if t["errors"] else "").replace("|", "\\|")
        el = t.get("elapsed_s")
        lines.append(f"| {t['name']} | {t['status']} | {t.get('attempts') or '—'} | "
                     f"{'—' if el is None else f'{el:.0f}'} | {t.get('host') or '—'} | {note} |")
    lines.append("")
    failed = [t for t in agg["trials"] if t["status"] == "failed"]
    if failed:
        lines += [f"**{len(failed)} trial(s) failed** and are left out of the statistics above; their logs are in "
                  "`logs/`, the last error of each in `sweep.json` (trials[].errors). Re-run the same command to "
                  "retry them (complete runs are skipped).", ""]
    lines.append("Files: `sweep.json` (this summary, per-seed values, curves, trials), `runs/<algo>_seed<k>/` "
                 "(each run: model, config, metrics.json, report.md), `logs/`.")
    return "\n".join(lines) + "\n"


def write_report(sweep_dir: Path, agg: dict) -> Path:
    """sweep.json, report.md and figures/ into ``sweep_dir``: built in a temporary folder, then renamed into
    place one by one (figures/, report.md, sweep.json last), so each one present is complete."""
    from hyperloop_env.benchmark import _jsonable

    sweep_dir = Path(sweep_dir)
    tmp = Path(tempfile.mkdtemp(prefix=".report-", dir=sweep_dir))
    old = None
    try:
        (tmp / "figures").mkdir()
        figures = {"curves": {}}
        if plot_final_metric(agg, tmp / "figures" / "final_wk_rms.png"):
            figures["final"] = "figures/final_wk_rms.png"
        for tag, label in CURVES:
            name = "learning_" + tag.replace("/", "_") + ".png"
            if plot_learning_curves(agg, tag, tmp / "figures" / name, label):
                figures["curves"][label] = f"figures/{name}"
        (tmp / "report.md").write_text(_markdown(agg, figures))
        (tmp / "sweep.json").write_text(json.dumps(_jsonable(agg), indent=2))
        dest = sweep_dir / "figures"
        if dest.exists():
            old = sweep_dir / f".figures.old-{os.getpid()}"
            os.replace(dest, old)
        os.replace(tmp / "figures", dest)
        os.replace(tmp / "report.md", sweep_dir / "report.md")
        os.replace(tmp / "sweep.json", sweep_dir / "sweep.json")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    return sweep_dir / "sweep.json"


# --------------------------------------------------------------------------- main


class _Lock:
    """One driver per sweep directory (an advisory ``flock``; where unsupported, no lock)."""

    def __init__(self, path: Path):
        self.path, self.f = path, None

    def __enter__(self):
        try:
            import fcntl
        except ImportError:  # pragma: no cover
            return self
        self.f = open(self.path, "w")
        try:
            fcntl.flock(self.f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self.f.close()
            raise CLIError(f"another sweep driver is running on {self.path.parent}") from None
        return self

    def __exit__(self, *exc):
        if self.f is not None:
            self.f.close()


def _check_sweep_args(sweep_dir: Path, train_args: list[str]):
    path = sweep_dir / "sweep_args.json"
    saved = _read_json(path)
    if saved is not None and saved.get("train_args") != train_args:
        raise CLIError(f"{sweep_dir} was run with other training arguments:\n  then: {' '.join(saved['train_args'])}"
                       f"\n  now:  {' '.join(train_args)}\nits complete runs would be mixed with new ones; choose "
                       "another --name (or --out), or delete that sweep")
    if saved is None:
        _atomic_write(path, json.dumps({"train_args": train_args}, indent=2))


def _run(args) -> int:
    from .train import CLIError as TrainCLIError
    from .train import env_short_name, resolve_env_id

    try:
        env_id = resolve_env_id(args.env)
    except TrainCLIError as e:
        raise CLIError(str(e)) from None
    if args.backend == "ray":
        try:
            __import__("ray")  # before anything is written
        except ImportError:
            raise CLIError("--backend ray needs Ray: pip install 'hyperloop_env[distributed]' "
                           "(or use --backend local)") from None
    train_args = _train_args(args, env_id)
    _check_train_args(train_args, args.algo)
    fail = _fail_spec(os.environ.get(FAIL_ENV))
    name = args.name or f"sweep_{'-'.join(args.algo)}_{env_short_name(env_id)}"
    sweep_dir = Path(args.out).resolve() / name
    sweep_dir.mkdir(parents=True, exist_ok=True)
    num_cpus = args.num_cpus or os.cpu_count() or 1
    t0 = time.perf_counter()
    with _Lock(sweep_dir / ".lock"):
        _check_sweep_args(sweep_dir, train_args)
        trials, specs = [], []
        for algo in args.algo:
            for seed in args.seeds:
                spec = TrialSpec(algo, seed, str(sweep_dir), tuple(train_args), threads=args.threads,
                                 cpus=args.cpus_per_trial, timeout_s=args.trial_timeout)
                t = {"algo": algo, "seed": seed, "name": spec.name, "run_dir": f"runs/{spec.name}",
                     "status": "pending", "attempts": 0, "errors": [], "elapsed_s": None, "host": None}
                if is_complete(spec.run_dir):
                    done = _read_json(spec.run_dir / DONE) or {}
                    t.update(status="skipped", elapsed_s=done.get("elapsed_s"), host=done.get("host"),
                             attempts=done.get("attempt"))
                else:
                    specs.append(spec)
                trials.append(t)
        skipped = [t["name"] for t in trials if t["status"] == "skipped"]
        print(f"sweep {name}: {len(trials)} trials ({', '.join(args.algo)} x seeds "
              f"{', '.join(map(str, args.seeds))}) -> {sweep_dir}", flush=True)
        if skipped:
            print(f"skipping {len(skipped)} complete run(s): {', '.join(skipped)}", flush=True)
        if specs:
            if args.backend == "ray":
                backend = RayBackend(args.address, None if args.address else num_cpus, args.cpus_per_trial)
                where = f"Ray ({args.address or f'local instance, {num_cpus} CPUs'})"
            else:
                slots = max(1, num_cpus // args.cpus_per_trial)
                backend = LocalBackend(min(slots, len(specs)))
                where = f"a local pool of {backend.slots} process(es)"
            print(f"running {len(specs)} trial(s) on {where}, {args.cpus_per_trial} CPU(s) each, "
                  f"up to {1 + args.max_retries} attempt(s)", flush=True)
            outcomes = {t["name"]: t for t in trials}
            try:
                _execute(backend, specs, args.max_retries, fail, outcomes)
            except KeyboardInterrupt:
                n = sum(is_complete(sweep_dir / t["run_dir"]) for t in trials)
                print(f"\ninterrupted: {n}/{len(trials)} runs complete in {sweep_dir / 'runs'}; run the same "
                      "command again to continue", file=sys.stderr, flush=True)
                return EXIT_INTERRUPTED
        meta = {"name": name, "env_id": env_id, "algos": args.algo, "seeds": args.seeds, "backend": args.backend,
                "address": args.address, "cpus_per_trial": args.cpus_per_trial, "max_retries": args.max_retries,
                "train_args": train_args, "finished": datetime.datetime.now().isoformat(timespec="seconds"),
                "driver_elapsed_s": time.perf_counter() - t0}
        agg = aggregate(sweep_dir, trials, meta)
        agg["meta"]["driver_elapsed_s"] = time.perf_counter() - t0
        path = write_report(sweep_dir, agg)
    failed = [t["name"] for t in trials if t["status"] == "failed"]
    _print_summary(agg)
    print(f"wrote {path}, {sweep_dir / 'report.md'} ({time.perf_counter() - t0:.0f} s)", flush=True)
    if failed:
        print(f"{len(failed)} trial(s) failed: {', '.join(failed)} (see {sweep_dir / 'logs'}); re-run the same "
              "command to retry them", file=sys.stderr, flush=True)
        return 1
    return 0


def _print_summary(agg: dict):
    lines = []
    for algo, by_sc in agg["summary"].items():
        cells = [f"{sc} {_fmt(e['wk_rms_m_s2'])}" for sc, e in by_sc.items()]
        lines.append(f"  {algo:>14} ({next(iter(by_sc.values()))['n_seeds']} seeds): " + ", ".join(cells))
    for ctrl, by_sc in agg["baselines"].items():
        lines.append(f"  {ctrl:>14}: " + ", ".join(f"{sc} {_fmt(e['wk_rms_m_s2'])}" for sc, e in by_sc.items()))
    if lines:
        print("Wk-weighted RMS body acceleration [m/s^2], mean ± 95 % CI:")
        print("\n".join(lines))


def main(argv=None) -> int:
    """Entry point of a sweep; returns the exit status (0: every trial complete, 1: some failed, 130: interrupted)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.backend is None:
        args.backend = "ray" if args.address else "local"
    elif args.address and args.backend != "ray":
        parser.error("--address is a Ray cluster address: it needs --backend ray")
    try:
        return _run(args)
    except CLIError as e:
        parser.exit(2, f"{parser.prog}: error: {e}\n")


if __name__ == "__main__":
    sys.exit(main())
