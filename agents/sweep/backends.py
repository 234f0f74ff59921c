"""Where the trials run (a local process pool or Ray tasks), and the loop that submits and retries them.

:class:`LocalBackend` (a process pool) and :class:`RayBackend` (Ray tasks) both run
:func:`agents.sweep.run_trial`; :func:`run_trials` submits the trials, retries the failed ones
and collects the outcomes."""

from __future__ import annotations

import dataclasses
import os
import sys

from .plan import CLIError, TrialSpec
from .process import init_pool_worker


# --------------------------------------------------------------------------- backends


def _trial_function():
    # by reference to the package (workers import agents.sweep), where the name is looked up at run time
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
            # each pool process dies with the driver, however the driver dies, and takes its trainer with it
            self._pool = ProcessPoolExecutor(max_workers=self.slots, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=init_pool_worker, initargs=(os.getpid(),))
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


def run_trials(backend, specs: list[TrialSpec], max_retries: int, fail: dict, outcomes: dict, log=print):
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
