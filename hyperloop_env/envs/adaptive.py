"""Serial or parallel, chosen by the clock: the vector env's kernel on a machine that may be busy.

The batched task step is a ``prange`` loop over the pods (``tasks``), run either on all
of numba's OpenMP threads or on the calling thread alone (:func:`one_thread`). The two
give the same results bit for bit (the pods are independent; only which thread visits
a pod differs). Which one is faster depends on what else runs on the machine:

* quiet: all threads, ~1.8x one thread on 2 cores;
* busy (other CPU-bound processes): OpenMP's workers are descheduled by the kernel's
  scheduler, each launch ends on a barrier that waits for the slowest of them, and the
  parallel step fell to a tenth of the serial one (2-core machine, two CPU-bound
  processes: 127k against 0.85-0.91M env-steps/s at 1024 pods; docs/model.md, Integrator).

No fixed setting wins both ways (``OMP_WAIT_POLICY=passive`` and the workqueue layer
lose about as much quiet as they gain busy), and the load on a shared machine comes
and goes. So :class:`AdaptiveKernel` measures: it runs the mode that is currently
faster, keeps a moving average of its step time, and now and then runs a few steps of
the other mode as a probe (the slowest of them is its new figure). A probe that loses doubles
the interval to the next one (up to ``max_interval`` steps), so on a steady machine the probes cost well under 1 %;
a probe that wins switches modes at once, and a slowdown of the current mode (load
arriving) shows in its average within a few steps. Written by hand because neither
numba nor OpenMP offers a choice by measured time (OpenMP's ``dynamic`` threads only
react to the load average, which lags by seconds).
"""

from __future__ import annotations

import os
import time

__all__ = ["AdaptiveKernel", "MODES", "one_thread"]

#: ``HYPERLOOP_ENV_PARALLEL``: "auto" (default), "parallel" (all threads) or "serial" (one thread) for every vector env
MODES = ("auto", "parallel", "serial")


def one_thread(parallel_kernel):
    """``parallel_kernel`` run on the calling thread alone (numba's thread count set to 1 for the call).

    Faster than the plain serial loop over the pods: the ``prange`` body is compiled as
    its own outlined function, which LLVM optimises better; measured side by side on the
    2-core machine, 1024 pods: 1.14M env-steps/s on one thread against 0.60M for the
    serial kernel (quiet), 0.95M against 0.44M with two CPU-bound processes running.
    """
    import numba

    def kernel(*args):
        n = numba.get_num_threads()
        numba.set_num_threads(1)
        try:
            return parallel_kernel(*args)
        finally:
            numba.set_num_threads(n)

    return kernel


def default_mode() -> str:
    mode = os.environ.get("HYPERLOOP_ENV_PARALLEL", "auto").strip().lower() or "auto"
    if mode not in MODES:
        raise ValueError(f"HYPERLOOP_ENV_PARALLEL must be one of {', '.join(MODES)}, got {mode!r}")
    return mode


class AdaptiveKernel:
    """Calls ``parallel(*args)`` or ``serial(*args)``, whichever has measured faster lately.

    Parameters
    ----------
    parallel, serial
        The two compiled kernels (same arguments, same results).
    mode
        "auto" (choose by measurement), "parallel" or "serial" (always that one).
    min_interval, max_interval
        Steps between probes of the other mode: reset to ``min_interval`` when a mode that held
        (for the interval it was entered with, or :attr:`HOLD` calls) is left because its time
        rose (the load changed), doubled after each probe that loses and when a mode is left
        sooner than that (entered on a lucky probe), at most ``max_interval``. A probe of the parallel
        mode on a busy machine costs ~10 serial steps each, so at 512 the probes took ~6 % of a
        loaded run; at 4096 under 1 %, while load arriving is still seen at once (the current
        mode's average) and load leaving within 4096 steps (a few seconds).
    alpha
        Weight of the newest sample in the current mode's moving average.
    margin
        A probe switches modes when its slowest call times ``margin`` beats the current mode's
        average; between probes, the current mode is left when its average exceeds ``margin``
        times the other's last figure and two of its last :attr:`SLOW_WINDOW` calls did too
        (so one slow step on a noisy machine does not switch, however slow).
    probe_len
        Consecutive calls of the other mode per probe; the slowest is its new figure.

    Why the slowest call: on the 2-core machine with two CPU-bound processes, the parallel
    step is bimodal, ~0.6 ms when both threads run and ~8 ms (a time slice) when one was
    descheduled, in runs of ~3 fast calls (1024 pods, 4,500 calls traced). A probe judged by
    its median switched to parallel on a lucky pair and paid a stall soon after, dozens of
    times a run: the auto mode then measured below the serial one (0.071x against 0.083x
    CartPoleVectorEnv, same run).
    """

    #: calls after which a mode entered on a probe counts as having held (see ``min_interval``)
    HOLD = 256
    #: the current mode is left only with two calls slower than the threshold among its last this many
    SLOW_WINDOW = 4
    _SLOW_MASK = (1 << SLOW_WINDOW) - 1

    def __init__(self, parallel, serial, mode: str = "auto", min_interval: int = 16, max_interval: int = 4096,
                 alpha: float = 0.2, margin: float = 1.2, probe_len: int = 3):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        self.kernels = {"parallel": parallel, "serial": serial}
        self.mode = mode
        self.min_interval = int(min_interval)
        self.max_interval = int(max_interval)
        self.alpha = float(alpha)
        self.margin = float(margin)
        self.probe_len = max(int(probe_len), 1)
        self._probe: list | None = None
        self.current = "serial" if mode == "serial" else "parallel"
        self.estimate = {"parallel": None, "serial": None}  # seconds per call
        self.interval = self.min_interval
        self.countdown = 4  # the first calls warm the parallel mode up (thread start, page faults)
        self.calls = {"parallel": 0, "serial": 0}
        self.switches = 0
        self._since_switch = 0  # calls of the current mode since it was entered
        self._entry_interval = self.interval  # the probe interval when it was entered
        self._slow = 0  # the last SLOW_WINDOW calls of the current mode as bits: 1 = slower than the threshold

    @property
    def other(self) -> str:
        return "serial" if self.current == "parallel" else "parallel"

    def __call__(self, *args):
        if self.mode != "auto":
            self.calls[self.mode] += 1
            return self.kernels[self.mode](*args)
        probing = self._probe is not None
        if not probing:
            self.countdown -= 1
            if self.countdown <= 0:
                self._probe = []  # the next probe_len calls run the other mode
                probing = True
        name = self.other if probing else self.current
        t0 = time.perf_counter()
        out = self.kernels[name](*args)
        dt = time.perf_counter() - t0
        self.calls[name] += 1
        if probing:
            self._probe.append(dt)
            if len(self._probe) >= self.probe_len:
                self._end_probe(name)
        else:
            self._since_switch += 1
            old = self.estimate[name]
            self.estimate[name] = dt if old is None else old + self.alpha * (dt - old)
            oth = self.estimate[self.other]
            limit = None if oth is None else self.margin * oth
            self._slow = ((self._slow << 1) | int(limit is not None and dt > limit)) & self._SLOW_MASK
            # leave on the average, but only with two slow calls among the last SLOW_WINDOW: one slow call (a
            # hiccup of a quiet machine) lifts the average but does not switch; time slices lost to other
            # processes (~8 ms stalls every few calls, see the class notes) do
            if limit is not None and self.estimate[name] > limit and bin(self._slow).count("1") >= 2:
                # a mode that held a while saw the machine change: probe it again soon. One left sooner was
                # entered on a lucky probe (or on a passing slowdown of the other): probe it less often
                held = self._since_switch >= min(self._entry_interval, self.HOLD)
                self.interval = self.min_interval if held else min(2 * self.interval, self.max_interval)
                self._switch()
        return out

    def _end_probe(self, name: str) -> None:
        # the slowest of a few consecutive calls: a mode that stalls once in them loses (see the class notes)
        est = float(max(self._probe))
        self._probe = None
        self.estimate[name] = est  # a probe replaces the other mode's (stale) figure
        cur = self.estimate[self.current]
        if cur is None or est * self.margin < cur:
            self._switch()
        else:
            self.interval = min(2 * self.interval, self.max_interval)
            self.countdown = self.interval

    def _switch(self) -> None:
        self.current = self.other
        self.switches += 1
        self._since_switch = 0
        self._entry_interval = self.interval
        self._slow = 0
        self.countdown = self.interval

    def stats(self) -> dict:
        """Calls per mode, switches and the current estimates [s per call] (for benchmarks and tests)."""
        return {"mode": self.mode, "current": self.current, "calls": dict(self.calls), "switches": self.switches,
                "estimate_s": dict(self.estimate), "probe_interval": self.interval}
