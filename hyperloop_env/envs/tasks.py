"""Task layer: observation, reward and termination as small pure (compiled) functions.

The Env classes own the random generator, time, spaces, rendering and bookkeeping;
the physics lives in :mod:`hyperloop_env.model.physics`. This module joins the two into a
fused batched "task step" so that one compiled call per control step does physics,
observation, reward and termination for one pod or a thousand: a Python loop over
those pieces would cost more than the physics itself.

Reward (per step)
-----------------
``r = −(ā/a_ref)² − w_u ⟨(F_a/F_max)²⟩ − w_x ⟨(Δ/Δ_max)²⟩ − w_h ⟨((h−h0)/(h0−h_min))²⟩ − w_d ⟨a_d²⟩``
with ``ā²`` the mean over corners of the squared body acceleration (raw, or ISO 2631
Wk-weighted when ``weighting="wk"``), Δ the suspension travel, h the air gap and a_d
the damper command in [-1, 1] (w_d = 0 by default: the damper is free, as in the paper).

A step that ends the episode (any termination) adds the ``termination`` term:
``−c_T · (steps left in the episode)``, so that ending an episode early never pays
(every other term is ≤ 0, so without it a crash after a few steps would score better
than surviving). The default c_T = 50 per step is the comfort cost of ~7 m/s² RMS body
acceleration, beyond what the passive suspension reaches on the roughest standard track.

Termination codes: 0 running, 1 contact (gap ≤ h_min), 2 suspension travel limit,
3 non-finite state, 4 air gap above its maximum (lift-off, beyond the range of the lift
law), 5 |pitch| above its limit; −1 means the action was not finite (nothing was advanced).

Cost (Safety-Gymnasium's convention, separate from the reward): per step, the number of
(corner, soft limit) pairs violated: |suspension travel| > ``cost_travel_m`` and
|h − h0| > ``cost_gap_deviation_m``; ``info["cost"]`` ≥ 0.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hyperloop_env.model.physics import (
    N_CSIG,
    P_FMAX,
    P_H0,
    P_L,
    S_ACT,
    S_BODY_ACC,
    S_BODY_Z,
    S_GAP,
    S_PRIM_ACC,
    S_TRACK,
    S_TRAVEL,
    S_TRAVEL_RATE,
    pod_advance,
    quarter_advance,
)
from hyperloop_env.model.physics import N_PARAMS as N_PARAMS_
from hyperloop_env.model.track import grid_elevation_at, track_elevation_at

# task parameter layout
(T_ACC_REF, T_W_EFFORT, T_W_TRAVEL, T_W_GAP, T_TRAVEL_LIMIT, T_MIN_GAP, T_USE_WK, T_STATE_OBS, T_NOISY, T_VEL_DECAY,
 T_W_DAMPER, T_MAX_GAP, T_MAX_PITCH, T_TERM_PENALTY, T_MAX_STEPS, T_COST_TRAVEL, T_COST_GAP) = range(17)
N_TASK = 17

TERMINATION_REASONS = {0: None, 1: "contact", 2: "travel_limit", 3: "non_finite", 4: "gap_range", 5: "pitch_limit",
                       -1: "invalid_action"}
REWARD_TERMS = ("comfort", "effort", "travel", "gap", "damper", "termination")
N_TERMS = len(REWARD_TERMS)

SENSOR_CHANNELS_CORNER = (
    ("air_gap_deviation", "m"),
    ("suspension_travel", "m"),
    ("suspension_travel_rate", "m/s"),
    ("body_acceleration", "m/s^2"),
    ("primary_acceleration", "m/s^2"),
)
#: appended after the corner blocks (and the pod's pitch rate and speed): per corner, the
#: on-board estimate of the body's vertical velocity (the noisy accelerometer reading through a
#: leaky integrator, time constant VELOCITY_ESTIMATE_TAU_S, i.e. a 0.08 Hz high-pass against drift),
#: then the actuator's force (load cell). With them the sensor observation carries, noisy, every
#: state of a corner that the full-state LQR uses.
SENSOR_EXTRA_CORNER = (
    ("body_velocity_estimate", "m/s"),
    ("actuator_force", "N"),
)
VELOCITY_ESTIMATE_TAU_S = 2.0
STATE_CHANNELS_CORNER = (
    ("z_p", "m"),
    ("zdot_p", "m/s"),
    ("z_s", "m"),
    ("zdot_s", "m/s"),
    ("z_t", "m"),
    ("actuator_force", "N"),
)

#: default sensor noise standard deviations, per channel (corner block), SI units
SENSOR_NOISE_CORNER = (1e-5, 1e-5, 1e-3, 1e-2, 1e-2)
SENSOR_NOISE_POD_EXTRA = (1e-4, 1e-2)  # pitch rate [rad/s], speed [m/s]
#: per corner, for SENSOR_EXTRA_CORNER: the estimate inherits the accelerometer's noise; load cell 10 N
SENSOR_NOISE_EXTRA_CORNER = (0.0, 10.0)


def sensor_noise_defaults(n_corners: int) -> tuple:
    """Default noise std of each sensor channel, in the order of :func:`observation_labels`."""
    extra = tuple(v for v in SENSOR_NOISE_EXTRA_CORNER for _ in range(n_corners))
    return SENSOR_NOISE_CORNER * n_corners + (SENSOR_NOISE_POD_EXTRA if n_corners == 2 else ()) + extra


def observation_labels(n_corners: int, state: bool) -> list[tuple[str, str]]:
    """Names and units of each observation index."""
    corners = ["front", "rear"] if n_corners == 2 else [""]
    block = STATE_CHANNELS_CORNER if state else SENSOR_CHANNELS_CORNER
    labels = []
    for c in corners:
        for name, unit in block:
            labels.append((f"{name}_{c}" if c else name, unit))
    if n_corners == 2:
        if not state:
            labels.append(("pitch_rate", "rad/s"))
        labels.append(("speed_deviation", "m/s"))
    if not state:
        for name, unit in SENSOR_EXTRA_CORNER:
            for c in corners:
                labels.append((f"{name}_{c}" if c else name, unit))
    return labels


def n_obs(n_corners: int, state: bool) -> int:
    return len(observation_labels(n_corners, state))


@numba.njit(cache=True)
def _sos_filter(sos, zi, x):
    """One sample through second-order sections (transposed direct form II), state zi (n_sec, 2)."""
    y = x
    for s in range(sos.shape[0]):
        b0, b1, b2, a0, a1, a2 = sos[s, 0], sos[s, 1], sos[s, 2], sos[s, 3], sos[s, 4], sos[s, 5]
        out = (b0 * y + zi[s, 0]) / a0
        zi[s, 0] = (b1 * y - a1 * out) / a0 + zi[s, 1]
        zi[s, 1] = (b2 * y - a2 * out) / a0
        y = out
    return y


@numba.njit(cache=True)
def _finite_row(a):
    for j in range(a.shape[0]):
        if not math.isfinite(a[j]):
            return False
    return True


@numba.njit(cache=True)
def _reward_and_status(sig, p, task, n_c, row, lay, terms, act):
    """Reward terms (into ``terms``) and the termination code of one pod after a step."""
    use_wk = task[T_USE_WK] != 0.0
    if use_wk:  # the Wk filter's sections and per-corner state live in the row
        nsec = lay[L_NSEC]
        sos = row[lay[L_SOS]:lay[L_SOS] + 6 * nsec].reshape((nsec, 6))
        wk = row[lay[L_WK]:lay[L_WK] + 2 * nsec * n_c].reshape((n_c, nsec, 2))
    acc2 = 0.0
    eff = 0.0
    trav = 0.0
    gapd = 0.0
    status = 0
    cost = 0.0
    h0 = p[P_H0]
    gap_scale = h0 - task[T_MIN_GAP]
    for c in range(n_c):
        o = c * N_CSIG
        a = sig[o + S_BODY_ACC]
        if use_wk:
            a = _sos_filter(sos, wk[c], a)
        acc2 += a * a
        fa = sig[o + 6] / p[P_FMAX]
        eff += fa * fa
        tr = sig[o + S_TRAVEL] / task[T_TRAVEL_LIMIT]
        trav += tr * tr
        gd = (sig[o + S_GAP] - h0) / gap_scale
        gapd += gd * gd
        if abs(sig[o + S_TRAVEL]) > task[T_COST_TRAVEL]:
            cost += 1.0
        if abs(sig[o + S_GAP] - h0) > task[T_COST_GAP]:
            cost += 1.0
        if sig[o + S_GAP] <= task[T_MIN_GAP]:
            status = 1
        elif abs(sig[o + S_TRAVEL]) >= task[T_TRAVEL_LIMIT] and status == 0:
            status = 2
        elif sig[o + S_GAP] >= task[T_MAX_GAP] and status == 0:
            status = 4
    if n_c == 2 and status == 0 and abs(sig[2 * N_CSIG]) >= task[T_MAX_PITCH]:
        status = 5
    row[lay[L_COST]] = cost
    ar = task[T_ACC_REF]
    terms[0] = -acc2 / n_c / (ar * ar)
    terms[1] = -task[T_W_EFFORT] * eff / n_c
    terms[2] = -task[T_W_TRAVEL] * trav / n_c
    terms[3] = -task[T_W_GAP] * gapd / n_c
    damp = 0.0
    for c in range(n_c):
        ad = min(max(act[2 * c + 1], -1.0), 1.0)
        damp += ad * ad
    terms[4] = -task[T_W_DAMPER] * damp / n_c  # -0.0 at the default weight 0: r is unchanged bit for bit
    terms[5] = -termination_penalty(row, lay, task) if status > 0 else 0.0
    return terms[0] + terms[1] + terms[2] + terms[3] + terms[4] + terms[5], status


@numba.njit(cache=True, inline="always")
def termination_penalty(row, lay, task):
    """c_T times the control steps left in the episode after this one (called before the step is counted)."""
    return task[T_TERM_PENALTY] * max(task[T_MAX_STEPS] - row[lay[L_ELAPSED]] - 1.0, 0.0)


@numba.njit(cache=True)
def _observe_quarter(y, sig, p, vref, state_obs, out):
    if state_obs:
        out[0] = y[0]
        out[1] = y[1]
        out[2] = y[2]
        out[3] = y[3]
        out[4] = sig[S_TRACK]
        out[5] = y[4]
    else:
        out[0] = sig[S_GAP] - p[P_H0]
        out[1] = sig[S_TRAVEL]
        out[2] = sig[S_TRAVEL_RATE]
        out[3] = sig[S_BODY_ACC]
        out[4] = sig[S_PRIM_ACC]
        out[5] = 0.0  # body velocity estimate: filled in by _emit from the noisy accelerometer
        out[6] = sig[S_ACT]


@numba.njit(cache=True)
def _observe_pod(y, sig, p, vref, state_obs, out):
    L2 = 0.5 * p[P_L]
    k = 0
    for c in range(2):
        o = c * N_CSIG
        if state_obs:
            sgn = 1.0 if c == 0 else -1.0
            out[k + 0] = y[6 + 2 * c]
            out[k + 1] = y[7 + 2 * c]
            out[k + 2] = sig[o + S_BODY_Z]
            out[k + 3] = y[3] + sgn * L2 * y[5]
            out[k + 4] = sig[o + S_TRACK]
            out[k + 5] = y[10 + c]
            k += 6
        else:
            out[k + 0] = sig[o + S_GAP] - p[P_H0]
            out[k + 1] = sig[o + S_TRAVEL]
            out[k + 2] = sig[o + S_TRAVEL_RATE]
            out[k + 3] = sig[o + S_BODY_ACC]
            out[k + 4] = sig[o + S_PRIM_ACC]
            k += 5
    v = 2 * N_CSIG
    if not state_obs:
        out[k] = sig[v + 1]
        k += 1
    out[k] = y[1] - vref
    if not state_obs:
        for c in range(2):
            out[k + 1 + c] = 0.0  # body velocity estimates: filled in by _emit
            out[k + 3 + c] = sig[c * N_CSIG + S_ACT]


_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S32 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(32)
_LO32 = np.uint64(0xFFFFFFFF)
_NOISE_TRIES = 16  # polar-method attempts per pair (all rejected: p = 0.215**16 ~ 2e-11)
_NOISE_STRIDE = np.uint64(256)  # hash indices per step: 16 pairs x 16 attempts (n_obs <= 32)


@numba.njit(cache=True, inline="always")
def _mix64(z):
    """SplitMix64's finaliser (Steele, Lea and Flood 2014): a counter-based uniform 64-bit hash."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@numba.njit(cache=True)
def _sensor_noise(row, lay, out):
    """Gaussian noise for one step of one pod, into ``out`` (n_obs): N(0, 1) times the channel std.

    Counter-based, in the kernel: hash(key, step counter, index) -> two 32-bit uniforms on
    (-1, 1) -> Marsaglia's polar method (no sin/cos: half the cost of Box-Muller, which was
    a quarter of a pod-step). The key comes from the pod's ``np_random`` at each reset, so
    a seed fixes the noise and pod i of a vector env sees exactly the noise of the single
    env seeded s+i. Drawing per pod from numpy instead costs a Generator call per pod
    (~5 µs x 1024 pods, or a 7 MB buffer of pre-drawn rows), a third of a vector step.
    """
    no = lay[L_NOBS]
    k0 = lay[L_KEY]
    key = (np.uint64(np.int64(row[k0])) << _S32) | np.uint64(np.int64(row[k0 + 1]))
    base = key + np.uint64(np.int64(row[lay[L_NCOUNT]])) * _NOISE_STRIDE * _GOLDEN
    sd = lay[L_NSTD]
    for q in range((no + 1) // 2):
        j = 2 * q
        if row[sd + j] == 0.0 and (j + 1 >= no or row[sd + j + 1] == 0.0):
            # a pair without noise (the pod's velocity estimates 12/13, which _emit overwrites): skip its
            # log and sqrt (an eighth of the noise, 2 % of a pod-step); the pairs are indexed by q, so the
            # others draw exactly what they drew before
            out[j] = 0.0
            if j + 1 < no:
                out[j + 1] = 0.0
            continue
        u = 0.0
        v = 0.0
        s = 0.0
        for t in range(_NOISE_TRIES):
            z = _mix64(base + np.uint64(q * _NOISE_TRIES + t + 1) * _GOLDEN)
            u = np.float64(z >> _S32) * 4.656612873077393e-10 - 1.0  # [-1, 1)
            v = np.float64(z & _LO32) * 4.656612873077393e-10 - 1.0
            s = u * u + v * v
            if 0.0 < s < 1.0:
                break
        if not (0.0 < s < 1.0):  # never in practice; keep the output finite and bounded
            u, v, s = 0.6, 0.0, 0.36
        f = math.sqrt(-2.0 * math.log(s) / s)
        out[j] = row[sd + j] * u * f
        if j + 1 < no:
            out[j + 1] = row[sd + j + 1] * v * f
    row[lay[L_NCOUNT]] += 1.0


@numba.njit(cache=True)
def _emit(row, lay, raw, noisy, dt, decay):
    """Sensor noise and delay: write the noisy reading into the ring, return the delayed one.

    With sensor observations, the body velocity estimates are formed here, from the noisy
    accelerometer readings: ``v <- decay v + dt a`` (a leaky integrator; state in the row).
    """
    no, D1 = lay[L_NOBS], lay[L_D1]
    steps = int(row[lay[L_STEPS]])
    slot = steps % D1
    h0 = lay[L_HIST] + slot * no
    hist = row[h0:h0 + no]
    if noisy:
        _sensor_noise(row, lay, hist)
        for j in range(no):
            hist[j] += raw[j]
    else:
        for j in range(no):
            hist[j] = raw[j]
    v0 = lay[L_VEL0]
    if v0 >= 0:
        e0 = lay[L_EST]
        for c in range(lay[L_NC]):
            v = row[e0 + c]
            if dt > 0.0:
                v = decay * v + dt * hist[5 * c + 3]  # channel 3 of each corner block: body acceleration
                row[e0 + c] = v
            hist[v0 + c] = v
    r0 = lay[L_HIST] + ((steps + 1) % D1) * no  # the oldest entry (D steps ago)
    o0 = lay[L_OBS]
    for j in range(no):
        row[o0 + j] = row[r0 + j]
    row[lay[L_STEPS]] = steps + 1


# Layout of the packed per-pod buffer ``fb`` (one float64 row per pod). Everything a
# task step reads or writes per pod lives in its row, so the compiled call takes three
# arrays: numba unboxes each array argument at ~0.1-0.2 µs, which at ~10 µs per
# single-env step was a fifth of it with the 16 arguments of the first version.
BLOCKS = ("state", "a", "b", "sig", "raw", "reward", "terms", "x0", "dx", "act", "params", "feats", "task", "sos",
          "wk", "steps", "status", "elapsed", "time", "nstd", "key", "ncount", "est", "hist", "obs", "cost")
(L_STATE, L_A, L_B, L_SIG, L_RAW, L_REWARD, L_TERMS, L_X0, L_DX, L_ACT, L_PARAMS, L_FEATS, L_TASK, L_SOS, L_WK,
 L_STEPS, L_STATUS, L_ELAPSED, L_TIME, L_NSTD, L_KEY, L_NCOUNT, L_EST, L_HIST, L_OBS, L_COST) = range(len(BLOCKS))
# sizes, after the offsets and the total width; L_VEL0: observation index of the first velocity estimate (-1: none)
(L_WIDTH, L_NSTATE, L_NSIG, L_NOBS, L_NACT, L_NSEC, L_D1, L_NC, L_NFEAT, L_VEL0) = range(len(BLOCKS), len(BLOCKS) + 10)


def make_layout(n_corners: int, n_state: int, n_sig: int, n_obs: int, n_sec: int, delay_steps: int,
                n_features: int, state_obs: bool = False) -> np.ndarray:
    """Column offsets of the blocks of ``BLOCKS`` in a row of the packed buffer, then its width and the sizes."""
    sizes = {"state": n_state, "sig": n_sig, "raw": n_obs, "terms": len(REWARD_TERMS), "act": 2 * n_corners, "params": N_PARAMS_,
             "feats": 4 * n_features, "task": N_TASK, "sos": 6 * n_sec, "wk": 2 * n_sec * n_corners,
             "nstd": n_obs, "key": 2, "est": n_corners, "hist": (delay_steps + 1) * n_obs, "obs": n_obs}
    offsets, o = [], 0
    for name in BLOCKS:
        offsets.append(o)
        o += sizes.get(name, 1)
    if n_obs > 32:
        raise ValueError(f"at most 32 observation channels (the noise hash's stride), got {n_obs}")
    vel0 = -1 if state_obs else n_obs - len(SENSOR_EXTRA_CORNER) * n_corners
    return np.array(offsets + [o, n_state, n_sig, n_obs, 2 * n_corners, n_sec, delay_steps + 1, n_corners, n_features,
                               vel0], dtype=np.int64)


@numba.njit(cache=True, inline="always")
def _blocks(row, lay):
    act = row[lay[L_ACT]:lay[L_ACT] + lay[L_NACT]]
    p = row[lay[L_PARAMS]:lay[L_PARAMS] + N_PARAMS_]
    feats = row[lay[L_FEATS]:lay[L_FEATS] + 4 * lay[L_NFEAT]]
    task = row[lay[L_TASK]:lay[L_TASK] + N_TASK]
    return act, p, feats, task


@numba.njit(cache=True, inline="always")
def _non_finite(row, lay, task, t0):
    """A non-finite state ends the episode like any termination: only the termination term counts."""
    for j in range(N_TERMS):
        row[t0 + j] = 0.0
    pen = -termination_penalty(row, lay, task)
    row[t0 + N_TERMS - 1] = pen
    row[lay[L_REWARD]] = pen
    row[lay[L_COST]] = 0.0


@numba.njit(cache=True, inline="always")
def _finish(row, lay, dt, st):
    row[lay[L_STATUS]] = st
    if dt > 0.0:
        row[lay[L_ELAPSED]] += 1.0
        row[lay[L_TIME]] = row[lay[L_ELAPSED]] * dt


@numba.njit(cache=True, inline="always")
def _pod_row(row, lay, grid, dt, nsub):
    """Physics + reward + termination + observation of one pod (its row); column ``a`` = V_ref, ``b`` = dV_ref/dt."""
    act, p, feats, task = _blocks(row, lay)
    if not _finite_row(act):
        row[lay[L_STATUS]] = -1.0
        return
    S0, G0, R0, T0 = lay[L_STATE], lay[L_SIG], lay[L_RAW], lay[L_TERMS]
    y = row[S0:S0 + lay[L_NSTATE]]
    sig = row[G0:G0 + lay[L_NSIG]]
    vref = row[lay[L_A]]
    dvref = row[lay[L_B]]
    pod_advance(y, vref, dvref, act, p, grid, row[lay[L_X0]], row[lay[L_DX]], feats, dt, nsub, sig)
    if not _finite_row(y):
        _non_finite(row, lay, task, T0)
        _finish(row, lay, dt, 3.0)
        return
    r, st = _reward_and_status(sig, p, task, 2, row, lay, row[T0:T0 + N_TERMS], act)
    row[lay[L_REWARD]] = r
    _finish(row, lay, dt, st)
    no = lay[L_NOBS]
    raw = row[R0:R0 + no]
    _observe_pod(y, sig, p, vref + dt * dvref, task[T_STATE_OBS] != 0.0, raw)
    _emit(row, lay, raw, task[T_NOISY] != 0.0, dt, task[T_VEL_DECAY])


@numba.njit(cache=True, inline="always")
def _quarter_row(row, lay, grid, dt, nsub):
    """As :func:`_pod_row` for a quarter suspension; column ``a`` = position [m], ``b`` = speed [m/s]."""
    act, p, feats, task = _blocks(row, lay)
    if not _finite_row(act):
        row[lay[L_STATUS]] = -1.0
        return
    S0, G0, R0, T0 = lay[L_STATE], lay[L_SIG], lay[L_RAW], lay[L_TERMS]
    y = row[S0:S0 + lay[L_NSTATE]]
    sig = row[G0:G0 + lay[L_NSIG]]
    speed = row[lay[L_B]]
    row[lay[L_A]] = quarter_advance(y, row[lay[L_A]], speed, act[0], act[1], p, grid, row[lay[L_X0]],
                                     row[lay[L_DX]], feats, dt, nsub, sig)
    if not _finite_row(y):
        _non_finite(row, lay, task, T0)
        _finish(row, lay, dt, 3.0)
        return
    r, st = _reward_and_status(sig, p, task, 1, row, lay, row[T0:T0 + N_TERMS], act)
    row[lay[L_REWARD]] = r
    _finish(row, lay, dt, st)
    no = lay[L_NOBS]
    raw = row[R0:R0 + no]
    _observe_quarter(y, sig, p, speed, task[T_STATE_OBS] != 0.0, raw)
    _emit(row, lay, raw, task[T_NOISY] != 0.0, dt, task[T_VEL_DECAY])


#: rows of the vector envs' per-step output block (see gather_outputs), before the gathered signals
(O_REWARD, O_TERMS, O_COST, O_TIME) = (0, 1, 1 + N_TERMS, 2 + N_TERMS)
N_OUT_FIXED = 3 + N_TERMS


@numba.njit(cache=True, inline="always")
def _gather_row(row, lay, sig_cols, max_steps, b, out, obs32, terminated, truncated):
    """Pod ``b``'s outputs (see :func:`gather_outputs`) from its row into the output arrays; True if its action
    was invalid (status −1)."""
    out[b, O_REWARD] = row[lay[L_REWARD]]
    t0 = lay[L_TERMS]
    for j in range(N_TERMS):
        out[b, O_TERMS + j] = row[t0 + j]
    out[b, O_COST] = row[lay[L_COST]]
    out[b, O_TIME] = row[lay[L_TIME]]
    g0 = lay[L_SIG]
    for j in range(sig_cols.shape[0]):
        out[b, N_OUT_FIXED + j] = row[g0 + sig_cols[j]]
    o0 = lay[L_OBS]
    for j in range(lay[L_NOBS]):
        obs32[b, j] = row[o0 + j]
    st = row[lay[L_STATUS]]
    term = st > 0.0
    terminated[b] = term
    truncated[b] = (row[lay[L_ELAPSED]] >= max_steps) and not term
    return st < 0.0


def _make_task_steps(parallel):
    rng_ = numba.prange if parallel else range

    def pod_task_step(fb, lay, grids, dt, nsub):
        """Physics + reward + termination + observation for B pods (:func:`_pod_row` on each row)."""
        for b in rng_(fb.shape[0]):
            _pod_row(fb[b], lay, grids[b], dt, nsub)

    def quarter_task_step(fb, lay, grids, dt, nsub):
        """As pod_task_step for quarter suspensions (:func:`_quarter_row`)."""
        for b in rng_(fb.shape[0]):
            _quarter_row(fb[b], lay, grids[b], dt, nsub)

    # The vector envs' step: the task step and gather_outputs in one pass, each pod's outputs written while its
    # row is in the cache. Two passes cost 35-80 µs more per 1024-pod step (one thread, side by side: the
    # gather's own 26 µs, and the task step's rows evicted from L2 by it), 4-8 % of the step.
    def pod_task_step_out(fb, lay, grids, dt, nsub, sig_cols, max_steps, out, obs32, terminated, truncated):
        """:func:`pod_task_step`, then each pod's outputs as :func:`gather_outputs` writes them."""
        for b in rng_(fb.shape[0]):
            row = fb[b]
            _pod_row(row, lay, grids[b], dt, nsub)
            _gather_row(row, lay, sig_cols, max_steps, b, out, obs32, terminated, truncated)

    def quarter_task_step_out(fb, lay, grids, dt, nsub, sig_cols, max_steps, out, obs32, terminated, truncated):
        """:func:`quarter_task_step`, then each pod's outputs as :func:`gather_outputs` writes them."""
        for b in rng_(fb.shape[0]):
            row = fb[b]
            _quarter_row(row, lay, grids[b], dt, nsub)
            _gather_row(row, lay, sig_cols, max_steps, b, out, obs32, terminated, truncated)

    return pod_task_step, quarter_task_step, pod_task_step_out, quarter_task_step_out


_p, _q, _po, _qo = _make_task_steps(False)
pod_task_step_serial = numba.njit(cache=True)(_p)
quarter_task_step_serial = numba.njit(cache=True)(_q)
pod_task_step_out_serial = numba.njit(cache=True)(_po)
quarter_task_step_out_serial = numba.njit(cache=True)(_qo)
_p, _q, _po, _qo = _make_task_steps(True)
pod_task_step_parallel = numba.njit(cache=True, parallel=True)(_p)
quarter_task_step_parallel = numba.njit(cache=True, parallel=True)(_q)
pod_task_step_out_parallel = numba.njit(cache=True, parallel=True)(_po)
quarter_task_step_out_parallel = numba.njit(cache=True, parallel=True)(_qo)


@numba.njit(cache=True)
def gather_outputs(fb, lay, sig_cols, max_steps, idx, out, obs32, terminated, truncated):
    """A vector step's outputs for pods ``idx``, written into fresh arrays the env hands out as they are.

    ``out`` (B, N_OUT_FIXED + len(sig_cols)) float64, per pod: reward, the reward terms, cost, time,
    then the signal columns ``sig_cols`` (pod-major: each pod writes one short run; signal-major
    rows 8 kB apart made every store of a pod hit the same L1 set, 6x slower); ``obs32``
    (B, n_obs) float32; ``terminated``, ``truncated`` (B,) bool (truncated: elapsed >=
    max_steps, not terminated). Returns how many of the pods carry an invalid action
    (status −1). One compiled pass instead of a dozen numpy copies and reductions over
    strided columns of ``fb`` (23 µs against ~70 µs at 1024 pods). Serial, so that it is
    fast under every threading layer: in parallel it saved ~8 µs under OpenMP, but under
    numba's workqueue layer its launch alone costs ~140 µs.
    """
    bad = 0
    for k in range(idx.shape[0]):
        b = idx[k]
        if _gather_row(fb[b], lay, sig_cols, max_steps, b, out, obs32, terminated, truncated):
            bad += 1
    return bad


@numba.njit(cache=True)
def preview_heights(fb, lay, grids, noise_grids, noise_dx, idx, n_ahead, dt, pod, half_spacing, out, col0):
    """Guideway preview into ``out[b, col0:]`` for pods ``idx``: per corner, the surveyed track heights
    [m] at the positions the corner reaches after 1, 2, …, ``n_ahead`` control steps at its current speed.

    The survey is the track (grid and analytic features) plus a survey error stored on its
    own grid from x = 0 at ``noise_dx`` (``noise_grids``, zero without survey noise; linear
    between its nodes), so the same spot reads the same in every step. ``pod``: the state's X and V give the body
    position and speed, the corners sit at X ± L/2; else (quarter) the row's position and speed.
    """
    s0, a0, b0, x00, dx0, f0 = lay[L_STATE], lay[L_A], lay[L_B], lay[L_X0], lay[L_DX], lay[L_FEATS]
    nf = 4 * lay[L_NFEAT]
    n_c = lay[L_NC]
    for k in range(idx.shape[0]):
        b = idx[k]
        row = fb[b]
        if pod:
            x, v = row[s0], row[s0 + 1]
        else:
            x, v = row[a0], row[b0]
        x0 = row[x00]
        dx = row[dx0]
        feats = row[f0:f0 + nf]
        j = col0
        for c in range(n_c):
            xc = x + (half_spacing if c == 0 else -half_spacing) if pod else x
            for i in range(1, n_ahead + 1):
                xa = xc + i * v * dt
                out[b, j] = track_elevation_at(xa, grids[b], x0, dx, feats) + grid_elevation_at(
                    xa, noise_grids[b], 0.0, noise_dx, feats)
                j += 1


def identity_sos() -> np.ndarray:
    """A pass-through filter (used when the reward is not frequency weighted)."""
    return np.array([[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]])
