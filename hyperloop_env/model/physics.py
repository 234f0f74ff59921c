"""Equations of motion of the quarter suspension and the 3-DOF pod.

Pure functions on arrays; nothing here imports gymnasium. The right-hand sides
are written once, per pod, as compiled (numba) functions, and the batched step
functions loop over a leading batch axis, so the single env, the vector env, the
reproduction and the solve_ivp reference all run the same equations.

Why numba: one control step of the 3-DOF pod is 4 RK4 substeps = 16 evaluations
of a 12-state right-hand side with two exponentials. In numpy that is hundreds of
small array operations (~100 µs per step); compiled it is a few µs per pod-step
(``python -m hyperloop_env.speed`` measures it against Pendulum-v1 and
CartPoleVectorEnv), which is what the speed targets need.

Coordinates (all perturbations about the equilibrium, z up, metres)
------------------------------------------------------------------
Quarter state ``[z_p, ż_p, z_s, ż_s, F_a]``: primary (magnet package) and secondary
(body) displacement and velocity, and the primary actuator's force [N].
Pod state ``[X, V, z_c, ż_c, θ, θ̇, z_pf, ż_pf, z_pr, ż_pr, F_af, F_ar]``: surge
position and speed of the centre of mass, heave of the centre of mass, pitch
(positive nose up), each corner's primary, and each corner's actuator force.
Corner 0 is the front (x = X + L/2, it meets the track first), corner 1 the rear.
The body corner heights are ``z_sf = z_c + (L/2)θ``, ``z_sr = z_c − (L/2)θ``.

Corner forces (eq. 10 with eq. 1a in place of eq. 9; docs/reference.md §3.1, §3.4)
------------------------------------------------------------------------------
``h = h0 + z_p − z_t``; magnetic force ``F_m = F_L(V, h) − W_q`` (nonlinear) or
``−k_m (z_p − z_t)`` (linear, eq. 9); secondary ``F_k = k_s (z_s − z_p)``,
damper ``F_b`` (passive ``b_s (ż_s − ż_p)``); actuator ``F_a``. Primary:
``m_p z̈_p = F_k + F_b + F_m + F_a``; body corner receives ``−(F_k + F_b + F_a)``.

The compiled code stays in this file (``hyperloop_env.model.kernel_cache`` watches it); the parameter
row's layout (``P_*``), its builders and the numpy force laws are in :mod:`~hyperloop_env.model.kernel_row`,
the kernels' Python wrappers in :mod:`~hyperloop_env.model.stepping`, the linear models in
:mod:`~hyperloop_env.model.linear`. Every name is re-exported here.
"""

from __future__ import annotations

import math
import os

import numba

if "NUMBA_THREADING_LAYER" not in os.environ and "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ:
    # OpenMP first. A parallel launch costs ~2 µs with it and ~140 µs with numba's workqueue
    # layer, whose workers sleep between launches (measured side by side on the 2-core VM,
    # a trivial prange kernel): at 1024 pods that was a ninth of a vector-env step, and at
    # PPO's 64 pods most of it. Torch keeps its own thread count (torch.set_num_threads(1)
    # before or after the first launch stays 1); PPO trained faster than with workqueue and
    # SAC within the run-to-run spread (docs/model.md, Integrator). GNU OpenMP cannot be used
    # in a process forked after it started: see _after_fork_in_child. NUMBA_THREADING_LAYER
    # overrides this.
    numba.config.THREADING_LAYER = "default"
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]

#: False in a process forked after its parent launched GNU OpenMP threads: numba would abort
#: the child at its first parallel launch ("fork() called from a process already using GNU
#: OpenMP"), so the batched steppers fall back to their serial kernels there (same results).
PARALLEL_OK = True


def _after_fork_in_child():
    global PARALLEL_OK
    try:
        from numba.np.ufunc import parallel as _par

        if _par._is_initialized and numba.threading_layer() == "omp":
            from numba.np.ufunc import omppool

            if omppool.openmp_vendor == "GNU":
                PARALLEL_OK = False
    except Exception:  # pragma: no cover - numba internals moved: keep the parallel kernels
        pass


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)

from hyperloop_env.model.kernel_row import (
    N_PARAMS,
    P_ALPHA,
    P_BETA,
    P_BS,
    P_CMAX,
    P_CMIN,
    P_DRANGE,
    P_FMAX,
    P_H,
    P_H0,
    P_I,
    P_KLIN,
    P_KS,
    P_KV,
    P_L,
    P_LD,
    P_LINEAR,
    P_LL,
    P_MP,
    P_MS,
    P_MTOT,
    P_PHYS,
    P_TAU,
    P_TAUD,
    P_V0,
    P_W,
    common_param_vector,
    drag_force,
    lift_force,
    magnetic_stiffness,
    pod_param_vector,
    quarter_param_vector,
)
from hyperloop_env.model.linear import (
    pod_state_space,
    quarter_matrices,
    quarter_state_space,
    quarter_transfer_functions,
)

__all__ = [
    "lift_force", "drag_force", "magnetic_stiffness", "quarter_param_vector", "pod_param_vector",
    "quarter_state_space",
    "quarter_transfer_functions", "pod_state_space", "QUARTER_STATE", "POD_STATE", "CORNER_SIGNALS",
    "VEHICLE_SIGNALS",
]

QUARTER_STATE = ("z_p", "zdot_p", "z_s", "zdot_s", "F_a")
POD_STATE = ("X", "V", "z_c", "zdot_c", "theta", "thetadot", "z_pf", "zdot_pf", "z_pr", "zdot_pr", "F_af", "F_ar")

#: Per-corner block of the signal vector written after each control step.
CORNER_SIGNALS = (
    "body_acc_m_s2",  # z̈_s of the body corner, mean over the control step (Δż_s/dt)
    "primary_acc_m_s2",  # mean over the control step
    "air_gap_m",  # absolute gap h
    "track_m",  # z_t under the corner
    "suspension_travel_m",  # z_s − z_p (deflection from static)
    "suspension_travel_rate_m_s",
    "actuator_force_N",  # on the primary (reaction on the body)
    "damper_force_N",  # on the primary (reaction on the body)
    "body_z_m",
    "primary_z_m",
    "actuator_power_W",  # F_a (ż_p − ż_s): mechanical power delivered
    "damper_command_N",  # the damper's realised command u_d (its first-order lag's state; = command if no lag)
    # means over the control step (composite trapezoid over the RK4 substeps' ends; the instantaneous value
    # at a zero-length step): what the power metrics and the energy balance integrate
    "actuator_power_mean_W",  # F_a (ż_p − ż_s), signed
    "actuator_abs_power_mean_W",  # |F_a (ż_p − ż_s)|
    "damper_power_mean_W",  # F_b (ż_s − ż_p): dissipated by the damper (≥ 0 in physical mode)
)
N_CSIG = len(CORNER_SIGNALS)
VEHICLE_SIGNALS = ("pitch_rad", "pitch_rate_rad_s", "speed_m_s", "position_m", "heave_acc_m_s2", "drag_N", "propulsion_N")
N_VSIG = len(VEHICLE_SIGNALS)
(S_BODY_ACC, S_PRIM_ACC, S_GAP, S_TRACK, S_TRAVEL, S_TRAVEL_RATE, S_ACT, S_DAMP, S_BODY_Z, S_PRIM_Z, S_POWER,
 S_DAMP_CMD, S_POWER_MEAN, S_ABS_POWER_MEAN, S_DAMP_POWER_MEAN) = range(N_CSIG)


def n_signals(n_corners: int) -> int:
    return n_corners * N_CSIG + N_VSIG


# ---------------------------------------------------------------------------
# Compiled right-hand sides (one copy of the equations)
from hyperloop_env.model.track import (
    FEATURE_BUMP,
    FEATURE_NONE,
    FEATURE_STEP,
    grid_elevation_at,
    track_elevation_at,
)

#: the integrator reads a track discontinuity this far inside the interval it integrates [m]
#: (at 150 m/s, 67 ns; a crossing time estimated from the surge speed errs far less at the
#: speed profiles the env accepts)
EDGE_EPS_M = 1e-5
#: after an edge, the rest of the control step is integrated with substeps this many times shorter: a step
#: excites the primary's fast mode (−1015 s⁻¹, hλ ≈ 1.3 at the default substep), whose RK4 error at the
#: default substep was 0.23 % of the body acceleration peak on step_1mm (tests/envs/test_env_dynamics.py: target 0.2 %)
EDGE_REFINE = 4


@numba.njit(cache=True, inline="always")
def _lag_factor(hh, taud):
    """e^(−hh/(2τ_d)): the damper lag's decay over half an RK4 step (1 without a lag)."""
    return math.exp(-0.5 * hh / taud) if taud > 0.0 else 1.0


@numba.njit(cache=True, inline="always")
def _has_edges(feats):
    """Whether the track has a step or a bump (sines are smooth: read where they are)."""
    for f in range(0, feats.shape[0], 4):
        kind = feats[f]
        if kind == FEATURE_NONE:
            break
        if kind == FEATURE_STEP or kind == FEATURE_BUMP:
            return True
    return False


@numba.njit(cache=True, inline="always")
def _edge_distance(x, feats):
    """Distance [m] from ``x`` to the next discontinuity ahead on the track (step, bump edge), or inf."""
    best = math.inf
    for f in range(0, feats.shape[0], 4):
        kind = feats[f]
        if kind == FEATURE_NONE:
            break
        if kind == FEATURE_STEP or kind == FEATURE_BUMP:
            d = feats[f + 2] - x
            if EDGE_EPS_M < d < best:
                best = d
            if kind == FEATURE_BUMP:
                d = feats[f + 2] + feats[f + 3] - x
                if EDGE_EPS_M < d < best:
                    best = d
    return best

# Fast-math without the no-NaN/no-inf assumptions, so non-finite states stay detectable.
_FM = {"contract", "arcp", "reassoc", "afn"}


@numba.njit(cache=True, inline="always", fastmath=_FM)
def _corner_s(z_p, v_p, z_s, v_s, z_t, F_a, u_d, lift_v, drag_v, p):
    """Forces of one corner (eq. 10 with eq. 1a in place of eq. 9) on scalars: (F on primary, F on body, F_damper, drag, gap).

    With the speed factors of eq. 1a/1b,
    ``lift_v = Λ_L V²/(V²+β²)`` and ``drag_v = Λ_D V/(V²+β²)``, computed once for both
    corners. Scalars in, a tuple out: the pod's RK4 below then keeps its whole state
    in registers, so the compiler can hoist every parameter load out of the substep
    loop (with arrays it must assume the stores alias them); about 2x faster.
    """
    gap = p[P_H0] + z_p - z_t
    if p[P_LINEAR] != 0.0:
        F_m = -p[P_KLIN] * (z_p - z_t)  # eq. 9
        # drag linearised about h0 too (K_xz of eq. 15), as in pod_state_space
        drag = drag_v * math.exp(-p[P_ALPHA] * p[P_H0]) * (1.0 - p[P_ALPHA] * (z_p - z_t))
    else:
        e = math.exp(-p[P_ALPHA] * gap)
        F_m = lift_v * e - p[P_W]  # eq. 1a, gravity W_q balanced separately
        drag = drag_v * e  # eq. 1b
    v_rel = v_s - v_p
    F_b = p[P_BS] * v_rel + u_d
    if p[P_PHYS] != 0.0:
        # dissipative damper: F_b = c v_rel with c in [c_min, c_max]; project the command
        lo = p[P_CMIN] * v_rel
        hi = p[P_CMAX] * v_rel
        if lo > hi:
            lo, hi = hi, lo
        F_b = min(max(F_b, lo), hi)
    F_k = p[P_KS] * (z_s - z_p)
    return F_k + F_b + F_m + F_a, -(F_k + F_b + F_a), F_b, drag, gap  # eq. 10a (+ actuator), 10b


@numba.njit(cache=True, inline="always")
def _clip1(a):
    if a > 1.0:
        return 1.0
    if a < -1.0:
        return -1.0
    return a


@numba.njit(cache=True, inline="always")
def _axpy5(y, a, k):
    return (y[0] + a * k[0], y[1] + a * k[1], y[2] + a * k[2], y[3] + a * k[3], y[4] + a * k[4])


@numba.njit(cache=True, inline="always")
def _axpy12(y, a, k):
    """``y + a k`` on 12-tuples (stays in registers)."""
    return (y[0] + a * k[0], y[1] + a * k[1], y[2] + a * k[2], y[3] + a * k[3], y[4] + a * k[4], y[5] + a * k[5],
            y[6] + a * k[6], y[7] + a * k[7], y[8] + a * k[8], y[9] + a * k[9], y[10] + a * k[10],
            y[11] + a * k[11])


@numba.njit(cache=True, inline="always")
def _rk4_12(y, h, k1, k2, k3, k4):
    c = h / 6.0
    return (y[0] + c * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]), y[1] + c * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            y[2] + c * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]), y[3] + c * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
            y[4] + c * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]), y[5] + c * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
            y[6] + c * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]), y[7] + c * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]),
            y[8] + c * (k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8]), y[9] + c * (k1[9] + 2.0 * k2[9] + 2.0 * k3[9] + k4[9]),
            y[10] + c * (k1[10] + 2.0 * k2[10] + 2.0 * k3[10] + k4[10]),
            y[11] + c * (k1[11] + 2.0 * k2[11] + 2.0 * k3[11] + k4[11]))


def _make_models(track_elevation_at, exact_edges):
    """The right-hand sides and steppers, compiled for one track lookup.

    Built twice: with :func:`~hyperloop_env.model.track.track_elevation_at` (grid plus analytic
    features) and with :func:`~hyperloop_env.model.track.grid_elevation_at` (grid only), which
    the steppers use when a track has no features (roughness, white noise). The mere
    presence of the feature code (a branch with ``sin`` calls) in the RK4 loop cost
    about half of a pod-step, even when never taken (2.2 -> 0.95 µs serial, side by side).
    One source, two compilations: still one copy of the equations.

    Not cached on disk (``cache=False``): numba keys a closure's cache entry on the
    pickled closure cells, and a dispatcher pickles with a per-process UUID, so these
    entries never matched in a new process and each process added files to
    ``__pycache__``. The module-level callers (``pod_advance``, the task steps) are
    cached with these bodies compiled into them.
    """

    @numba.njit(inline="always", fastmath=_FM)
    def _quarter_rhs_s(y, x_pos, V, F_cmd, u_d, p, grid, x0, dx, feats):
        """Right-hand side of eq. 10 (with eq. 1a) for one quarter; ``y`` a 5-tuple.

        Returns ``(dy, z_t, gap, F_damper, drag)``.
        """
        z_t = track_elevation_at(x_pos, grid, x0, dx, feats)
        inv = 1.0 / (V * V + p[P_BETA] ** 2)
        fp, fb, Fd, drag, gap = _corner_s(y[0], y[1], y[2], y[3], z_t, y[4], u_d, p[P_LL] * V * V * inv,
                                          p[P_LD] * V * inv, p)
        dF = (F_cmd - y[4]) / p[P_TAU] if p[P_TAU] > 0.0 else 0.0
        return (y[1], fp / p[P_MP], y[3], fb / p[P_MS], dF), z_t, gap, Fd, drag


    @numba.njit(fastmath=_FM)
    def quarter_rhs(y, x_pos, V, F_cmd, u_d, p, grid, x0, dx, feats, dy, f):
        """Array form of :func:`_quarter_rhs_s` (for solve_ivp): dy, and f = [., ., F_damper, drag, gap]."""
        d, z_t, gap, Fd, drag = _quarter_rhs_s((y[0], y[1], y[2], y[3], y[4]), x_pos, V, F_cmd, u_d, p, grid, x0, dx,
                                               feats)
        for j in range(5):
            dy[j] = d[j]
        f[2], f[3], f[4] = Fd, drag, gap
        return z_t


    @numba.njit(inline="always", fastmath=_FM)
    def _pod_rhs_s(y, Vref, dVref, F_cmd0, F_cmd1, u_d0, u_d1, p, grid, x0, dx, feats, e0, xoff=0.0):
        """Right-hand side of eq. 13 for one pod; ``y`` a 12-tuple, ``e0 = exp(−α h0)``.

        ``xoff`` shifts where the track is read (the integrator reads a track
        discontinuity from inside the interval it integrates, see ``pod_advance``).

        Returns ``(dy, P, drag, gap_f, gap_r, F_damper_f, F_damper_r)``.
        """
        L2 = 0.5 * p[P_L]
        V = y[1]
        inv = 1.0 / (V * V + p[P_BETA] ** 2)
        lift_v = p[P_LL] * V * V * inv
        drag_v = p[P_LD] * V * inv
        z_tf = track_elevation_at(y[0] + L2 + xoff, grid, x0, dx, feats)
        z_tr = track_elevation_at(y[0] - L2 + xoff, grid, x0, dx, feats)
        fp0, fb0, Fd0, d0, g0 = _corner_s(y[6], y[7], y[2] + L2 * y[4], y[3] + L2 * y[5], z_tf, y[10], u_d0, lift_v,
                                          drag_v, p)
        fp1, fb1, Fd1, d1, g1 = _corner_s(y[8], y[9], y[2] - L2 * y[4], y[3] - L2 * y[5], z_tr, y[11], u_d1, lift_v,
                                          drag_v, p)
        m_tot = p[P_MTOT]
        # propulsion: drag feed-forward at the equilibrium gap plus a speed loop (docs/reference.md §3.5)
        P = 2.0 * drag_v * e0 + m_tot * (dVref + p[P_KV] * (Vref - V))
        drag = d0 + d1
        if p[P_TAU] > 0.0:
            dF0 = (F_cmd0 - y[10]) / p[P_TAU]
            dF1 = (F_cmd1 - y[11]) / p[P_TAU]
        else:
            dF0 = 0.0
            dF1 = 0.0
        dy = (
            V,
            (P - drag) / m_tot,  # eq. 13, surge
            y[3],
            (fb0 + fb1) / p[P_MS],  # eq. 13, heave (gravity balanced, see params)
            y[5],
            # eq. 13, pitch: lift moments at ±L/2; drag and propulsion act in the levitation
            # plane H below the centre of mass (nose down for drag, nose up for thrust)
            (L2 * (fb0 - fb1) + p[P_H] * (P - drag)) / p[P_I],
            y[7],
            fp0 / p[P_MP],
            y[9],
            fp1 / p[P_MP],
            dF0,
            dF1,
        )
        return dy, P, drag, g0, g1, Fd0, Fd1


    @numba.njit(fastmath=_FM)
    def pod_rhs(y, Vref, dVref, F_cmd0, F_cmd1, u_d0, u_d1, p, grid, x0, dx, feats, dy, f0, f1):
        """Array form of :func:`_pod_rhs_s` (for solve_ivp and linearisation): dy, and per corner
        f = [F on primary, F on body, F_damper, drag, gap] (the first two of them not filled)."""
        yt = (y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7], y[8], y[9], y[10], y[11])
        d, P, drag, g0, g1, Fd0, Fd1 = _pod_rhs_s(yt, Vref, dVref, F_cmd0, F_cmd1, u_d0, u_d1, p, grid, x0, dx, feats,
                                                  math.exp(-p[P_ALPHA] * p[P_H0]))
        for j in range(12):
            dy[j] = d[j]
        f0[2], f0[4] = Fd0, g0
        f1[2], f1[4] = Fd1, g1
        f0[3] = f1[3] = 0.5 * drag
        return P


    @numba.njit(inline="always", fastmath=_FM)
    def _quarter_rk4(s, xp, V, F_cmd, u_c, u, hh, ah, p, grid, x0, dx, feats, eps):
        """One RK4 step of length ``hh`` from position ``xp``; returns (state, realised damper command, damper
        force at the step's start).

        The damper's realised command follows ``u_c`` through its first-order lag, exactly
        for a held command: ``u(t) = u_c + (u − u_c) e^(−t/τ_d)`` at the stage times, with
        ``ah = e^(−hh/(2τ_d))`` (:func:`_lag_factor`; 1 without a lag, where u = u_c). ``eps``
        reads the track just inside the interval at its ends (0 on a smooth track).
        """
        um = u_c + (u - u_c) * ah
        ue = u_c + (u - u_c) * (ah * ah)
        r1 = _quarter_rhs_s(s, xp + eps, V, F_cmd, u, p, grid, x0, dx, feats)
        k1 = r1[0]
        k2 = _quarter_rhs_s(_axpy5(s, 0.5 * hh, k1), xp + 0.5 * hh * V, V, F_cmd, um, p, grid, x0, dx, feats)[0]
        k3 = _quarter_rhs_s(_axpy5(s, 0.5 * hh, k2), xp + 0.5 * hh * V, V, F_cmd, um, p, grid, x0, dx, feats)[0]
        k4 = _quarter_rhs_s(_axpy5(s, hh, k3), xp + hh * V - eps, V, F_cmd, ue, p, grid, x0, dx, feats)[0]
        c = hh / 6.0
        s = (s[0] + c * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]), s[1] + c * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
             s[2] + c * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]), s[3] + c * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
             s[4] + c * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]))
        return s, ue, r1[3]


    @numba.njit(fastmath=_FM)
    def quarter_advance(y, x_pos, V, a_act, a_damp, p, grid, x0, dx, feats, dt, nsub, sig):
        """One control step of one quarter suspension (RK4, ``nsub`` substeps, zero-order hold).

        The state lives in registers during the step (see :func:`_corner_s`). On a track
        with steps or bumps, a substep that contains one of their edges is split there,
        so the discontinuity is integrated at the right instant (``exact_edges``).
        """
        F_cmd = _clip1(a_act) * p[P_FMAX]
        u_c = _clip1(a_damp) * p[P_DRANGE]
        taud = p[P_TAUD]
        u = sig[S_DAMP_CMD] if taud > 0.0 else u_c
        if p[P_TAU] <= 0.0:
            y[4] = F_cmd
        h = dt / nsub
        ah_h = _lag_factor(h, taud)
        s = (y[0], y[1], y[2], y[3], y[4])
        xp = x_pos
        vp0 = y[1]
        vs0 = y[3]
        eps = EDGE_EPS_M if exact_edges and _has_edges(feats) else 0.0
        hmax = h
        # step means of the powers: composite trapezoid over the substeps' ends (hp: the last substep's length)
        ea = 0.0
        eab = 0.0
        ed = 0.0
        hp = 0.0
        for _ in range(nsub):
            if exact_edges and eps > 0.0:
                rem = h
                while rem > 0.0:
                    hh = min(rem, hmax)
                    dist = _edge_distance(xp, feats)
                    if dist < hh * V:
                        hh = dist / V
                        hmax = h / EDGE_REFINE  # the edge excites the fast primary mode: finer steps after it
                    ah = ah_h if hh == h else _lag_factor(hh, taud)
                    s1, u, fd = _quarter_rk4(s, xp, V, F_cmd, u_c, u, hh, ah, p, grid, x0, dx, feats, eps)
                    w = 0.5 * (hp + hh)
                    pa = s[4] * (s[1] - s[3])
                    ea += w * pa
                    eab += w * abs(pa)
                    ed += w * fd * (s[3] - s[1])
                    hp = hh
                    s = s1
                    xp += hh * V
                    rem -= hh
            else:
                s1, u, fd = _quarter_rk4(s, xp, V, F_cmd, u_c, u, h, ah_h, p, grid, x0, dx, feats, 0.0)
                w = 0.5 * (hp + h)
                pa = s[4] * (s[1] - s[3])
                ea += w * pa
                eab += w * abs(pa)
                ed += w * fd * (s[3] - s[1])
                hp = h
                s = s1
                xp += h * V
        d, z_t, gap, Fd, drag = _quarter_rhs_s(s, xp, V, F_cmd, u, p, grid, x0, dx, feats)
        pa = s[4] * (s[1] - s[3])
        pd = Fd * (s[3] - s[1])
        if dt > 0.0:
            w = 0.5 * hp
            sig[S_POWER_MEAN] = (ea + w * pa) / dt
            sig[S_ABS_POWER_MEAN] = (eab + w * abs(pa)) / dt
            sig[S_DAMP_POWER_MEAN] = (ed + w * pd) / dt
        else:
            sig[S_POWER_MEAN] = pa
            sig[S_ABS_POWER_MEAN] = abs(pa)
            sig[S_DAMP_POWER_MEAN] = pd
        for j in range(5):
            y[j] = s[j]
        if dt > 0.0:
            # accelerations are the mean over the control step (Δv/dt), as an averaging
            # (integrate-and-dump) accelerometer reports them: an end-of-step sample would
            # alias the content above the control Nyquist and could be gamed by a controller
            a_s = (y[3] - vs0) / dt
            a_p = (y[1] - vp0) / dt
        else:
            a_s, a_p = d[3], d[1]
        sig[S_BODY_ACC] = a_s
        sig[S_PRIM_ACC] = a_p
        sig[S_GAP] = gap
        sig[S_TRACK] = z_t
        sig[S_TRAVEL] = y[2] - y[0]
        sig[S_TRAVEL_RATE] = y[3] - y[1]
        sig[S_ACT] = y[4]
        sig[S_DAMP] = Fd
        sig[S_BODY_Z] = y[2]
        sig[S_PRIM_Z] = y[0]
        sig[S_POWER] = y[4] * (y[1] - y[3])
        sig[S_DAMP_CMD] = u
        o = N_CSIG
        sig[o + 0] = 0.0
        sig[o + 1] = 0.0
        sig[o + 2] = V
        sig[o + 3] = xp
        sig[o + 4] = a_s
        sig[o + 5] = drag
        sig[o + 6] = drag
        return xp


    @numba.njit(inline="always", fastmath=_FM)
    def _pod_rk4(s, Vref, dVref, F0, F1, uc0, uc1, u0, u1, hh, ah, p, grid, x0, dx, feats, e0, eps):
        """One RK4 step of the pod (see :func:`_quarter_rk4`); returns (state, u_front, u_rear, and the
        dampers' forces at the step's start, front and rear)."""
        a2 = ah * ah
        um0 = uc0 + (u0 - uc0) * ah
        ue0 = uc0 + (u0 - uc0) * a2
        um1 = uc1 + (u1 - uc1) * ah
        ue1 = uc1 + (u1 - uc1) * a2
        r1 = _pod_rhs_s(s, Vref, dVref, F0, F1, u0, u1, p, grid, x0, dx, feats, e0, eps)
        k1 = r1[0]
        k2 = _pod_rhs_s(_axpy12(s, 0.5 * hh, k1), Vref, dVref, F0, F1, um0, um1, p, grid, x0, dx, feats, e0)[0]
        k3 = _pod_rhs_s(_axpy12(s, 0.5 * hh, k2), Vref, dVref, F0, F1, um0, um1, p, grid, x0, dx, feats, e0)[0]
        k4 = _pod_rhs_s(_axpy12(s, hh, k3), Vref, dVref, F0, F1, ue0, ue1, p, grid, x0, dx, feats, e0, -eps)[0]
        return _rk4_12(s, hh, k1, k2, k3, k4), ue0, ue1, r1[5], r1[6]


    @numba.njit(fastmath=_FM)
    def pod_advance(y, Vref, dVref, action, p, grid, x0, dx, feats, dt, nsub, sig):
        """One control step of one pod (RK4, ``nsub`` substeps, zero-order hold on the commands).

        ``action = [actuator_front, damper_front, actuator_rear, damper_rear]`` in [-1, 1].
        The state lives in registers during the step (see :func:`_corner_s`).
        """
        F0 = _clip1(action[0]) * p[P_FMAX]
        uc0 = _clip1(action[1]) * p[P_DRANGE]
        F1 = _clip1(action[2]) * p[P_FMAX]
        uc1 = _clip1(action[3]) * p[P_DRANGE]
        taud = p[P_TAUD]
        if taud > 0.0:  # the dampers' realised commands (lag states) from the previous step
            ud0 = sig[S_DAMP_CMD]
            ud1 = sig[N_CSIG + S_DAMP_CMD]
        else:
            ud0 = uc0
            ud1 = uc1
        if p[P_TAU] <= 0.0:
            y[10] = F0
            y[11] = F1
        h = dt / nsub
        ah_h = _lag_factor(h, taud)
        e0 = math.exp(-p[P_ALPHA] * p[P_H0])
        L2 = 0.5 * p[P_L]
        s = (y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7], y[8], y[9], y[10], y[11])
        v_c0 = y[3]
        w0 = y[5]
        vpf0 = y[7]
        vpr0 = y[9]
        eps = EDGE_EPS_M if exact_edges and _has_edges(feats) else 0.0
        hmax = h
        # step means of the powers per corner: composite trapezoid over the substeps' ends (see quarter_advance)
        ea0 = ea1 = eab0 = eab1 = ed0 = ed1 = 0.0
        hp = 0.0
        for _ in range(nsub):
            if exact_edges and eps > 0.0:
                rem = h
                while rem > 0.0:
                    hh = min(rem, hmax)
                    V = s[1]
                    dist = min(_edge_distance(s[0] + L2, feats), _edge_distance(s[0] - L2, feats))
                    if V > 0.0 and dist < hh * V:
                        hh = dist / V  # to the first edge under either corner (V changes little in hh)
                        hmax = h / EDGE_REFINE  # see quarter_advance
                    ah = ah_h if hh == h else _lag_factor(hh, taud)
                    s1, ud0, ud1, fd0, fd1 = _pod_rk4(s, Vref, dVref, F0, F1, uc0, uc1, ud0, ud1, hh, ah, p, grid,
                                                      x0, dx, feats, e0, eps)
                    w = 0.5 * (hp + hh)
                    # written as the signals below are (F_a (ż_p − ż_s), ż_s − ż_p), so that the compiler's
                    # fast-math rewriting of the shared terms leaves the signals' values as they were
                    vs0 = s[3] + 1.0 * L2 * s[5]
                    vs1 = s[3] + -1.0 * L2 * s[5]
                    pa0 = s[10] * (s[7] - vs0)
                    pa1 = s[11] * (s[9] - vs1)
                    ea0 += w * pa0
                    ea1 += w * pa1
                    eab0 += w * abs(pa0)
                    eab1 += w * abs(pa1)
                    ed0 += w * fd0 * (vs0 - s[7])
                    ed1 += w * fd1 * (vs1 - s[9])
                    hp = hh
                    s = s1
                    Vref += hh * dVref
                    rem -= hh
            else:
                s1, ud0, ud1, fd0, fd1 = _pod_rk4(s, Vref, dVref, F0, F1, uc0, uc1, ud0, ud1, h, ah_h, p, grid, x0,
                                                  dx, feats, e0, 0.0)
                w = 0.5 * (hp + h)
                vs0 = s[3] + 1.0 * L2 * s[5]  # as above
                vs1 = s[3] + -1.0 * L2 * s[5]
                pa0 = s[10] * (s[7] - vs0)
                pa1 = s[11] * (s[9] - vs1)
                ea0 += w * pa0
                ea1 += w * pa1
                eab0 += w * abs(pa0)
                eab1 += w * abs(pa1)
                ed0 += w * fd0 * (vs0 - s[7])
                ed1 += w * fd1 * (vs1 - s[9])
                hp = h
                s = s1
                Vref += h * dVref
        d, P, drag, g0, g1, Fd0, Fd1 = _pod_rhs_s(s, Vref, dVref, F0, F1, ud0, ud1, p, grid, x0, dx, feats, e0)
        for j in range(12):
            y[j] = s[j]
        if dt > 0.0:  # mean accelerations over the control step (see quarter_advance)
            a_c = (y[3] - v_c0) / dt
            a_w = (y[5] - w0) / dt
            a_pf = (y[7] - vpf0) / dt
            a_pr = (y[9] - vpr0) / dt
        else:
            a_c, a_w, a_pf, a_pr = d[3], d[5], d[7], d[9]
        for c in range(2):
            o = c * N_CSIG
            sgn = 1.0 if c == 0 else -1.0
            ip = 6 + 2 * c
            gap = g0 if c == 0 else g1
            z_s = y[2] + sgn * L2 * y[4]
            v_s = y[3] + sgn * L2 * y[5]
            sig[o + S_BODY_ACC] = a_c + sgn * L2 * a_w
            sig[o + S_PRIM_ACC] = a_pf if c == 0 else a_pr
            sig[o + S_GAP] = gap
            sig[o + S_TRACK] = p[P_H0] + y[ip] - gap  # h = h0 + z_p - z_t
            sig[o + S_TRAVEL] = z_s - y[ip]
            sig[o + S_TRAVEL_RATE] = v_s - y[ip + 1]
            sig[o + S_ACT] = y[10 + c]
            sig[o + S_DAMP] = Fd0 if c == 0 else Fd1
            sig[o + S_BODY_Z] = z_s
            sig[o + S_PRIM_Z] = y[ip]
            sig[o + S_POWER] = y[10 + c] * (y[ip + 1] - v_s)
            sig[o + S_DAMP_CMD] = ud0 if c == 0 else ud1
        # the step means end on the signals just written (computed from them, so that adding the means left every
        # other signal's arithmetic as it was, bit for bit)
        w = 0.5 * hp
        pa0, pa1 = sig[S_POWER], sig[N_CSIG + S_POWER]
        pd0 = Fd0 * sig[S_TRAVEL_RATE]
        pd1 = Fd1 * sig[N_CSIG + S_TRAVEL_RATE]
        if dt > 0.0:
            sig[S_POWER_MEAN] = (ea0 + w * pa0) / dt
            sig[N_CSIG + S_POWER_MEAN] = (ea1 + w * pa1) / dt
            sig[S_ABS_POWER_MEAN] = (eab0 + w * abs(pa0)) / dt
            sig[N_CSIG + S_ABS_POWER_MEAN] = (eab1 + w * abs(pa1)) / dt
            sig[S_DAMP_POWER_MEAN] = (ed0 + w * pd0) / dt
            sig[N_CSIG + S_DAMP_POWER_MEAN] = (ed1 + w * pd1) / dt
        else:
            sig[S_POWER_MEAN], sig[N_CSIG + S_POWER_MEAN] = pa0, pa1
            sig[S_ABS_POWER_MEAN], sig[N_CSIG + S_ABS_POWER_MEAN] = abs(pa0), abs(pa1)
            sig[S_DAMP_POWER_MEAN], sig[N_CSIG + S_DAMP_POWER_MEAN] = pd0, pd1
        o = 2 * N_CSIG
        sig[o + 0] = y[4]
        sig[o + 1] = y[5]
        sig[o + 2] = y[1]
        sig[o + 3] = y[0]
        sig[o + 4] = a_c
        sig[o + 5] = drag
        sig[o + 6] = P
        return Vref

    return _quarter_rhs_s, quarter_rhs, _pod_rhs_s, pod_rhs, quarter_advance, pod_advance


_FULL = _make_models(track_elevation_at, True)
_GRID = _make_models(grid_elevation_at, False)
_quarter_rhs_s, quarter_rhs, _pod_rhs_s, pod_rhs = _FULL[:4]
_FULL_QA, _FULL_PA = _FULL[4:]
_GRID_QA, _GRID_PA = _GRID[4:]


@numba.njit(cache=True)
def quarter_advance(y, x_pos, V, a_act, a_damp, p, grid, x0, dx, feats, dt, nsub, sig):
    """One control step of one quarter suspension (RK4, ``nsub`` substeps, zero-order hold); see ``_make_models``."""
    if feats[0] == FEATURE_NONE:
        return _GRID_QA(y, x_pos, V, a_act, a_damp, p, grid, x0, dx, feats, dt, nsub, sig)
    return _FULL_QA(y, x_pos, V, a_act, a_damp, p, grid, x0, dx, feats, dt, nsub, sig)


@numba.njit(cache=True)
def pod_advance(y, Vref, dVref, action, p, grid, x0, dx, feats, dt, nsub, sig):
    """One control step of one pod (RK4, ``nsub`` substeps, zero-order hold); see ``_make_models``.

    ``action = [actuator_front, damper_front, actuator_rear, damper_rear]`` in [-1, 1].
    """
    if feats[0] == FEATURE_NONE:
        return _GRID_PA(y, Vref, dVref, action, p, grid, x0, dx, feats, dt, nsub, sig)
    return _FULL_PA(y, Vref, dVref, action, p, grid, x0, dx, feats, dt, nsub, sig)


def _make_batch(parallel: bool):
    rng_ = numba.prange if parallel else range

    def quarter_batch(states, positions, speeds, actions, params, grids, x0s, dxs, feats, dt, nsub, signals):
        for b in rng_(states.shape[0]):
            positions[b] = quarter_advance(
                states[b], positions[b], speeds[b], actions[b, 0], actions[b, 1], params[b],
                grids[b], x0s[b], dxs[b], feats[b], dt, nsub, signals[b],
            )

    def pod_batch(states, vrefs, dvrefs, actions, params, grids, x0s, dxs, feats, dt, nsub, signals):
        for b in rng_(states.shape[0]):
            pod_advance(states[b], vrefs[b], dvrefs[b], actions[b], params[b], grids[b], x0s[b], dxs[b], feats[b],
                         dt, nsub, signals[b])

    return quarter_batch, pod_batch


_qb, _pb = _make_batch(False)
quarter_step_serial = numba.njit(cache=True)(_qb)
pod_step_serial = numba.njit(cache=True)(_pb)
_qb, _pb = _make_batch(True)
quarter_step_parallel = numba.njit(cache=True, parallel=True)(_qb)
pod_step_parallel = numba.njit(cache=True, parallel=True)(_pb)
