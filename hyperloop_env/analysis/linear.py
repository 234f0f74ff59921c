"""The linearised pod in closed loop with a controller's linear realisation: frequency responses and margins.

The plant is :func:`hyperloop_env.model.linear.pod_state_space` (heave, pitch, two primaries; the
drag's lever H) plus what the env has around it: the surge speed loop (its propulsion reacts to the
drag's change with the gap, a pitch moment through H), the physical actuator's and damper's
first-order lags, the env's own discretisation (``substeps`` RK4 steps per control step, commands
held), and the env's observation at each sample (the averaging accelerometers' step means
``(ż_k − ż_k−1)/dt``; the load cell). The controller comes through its public
``discrete_realisation()`` (its ``linear_system()``: one corner's LTI filter from the corner's
observation block to its two actions, the clip left out), run on each corner as the env does.

A sinusoidal guideway is not held over a step: python-control's ``c2d`` discretises held inputs
only, so the track's entry into the sampled loop is written here (:func:`rk4_track_map`): RK4 reads
the track at its stage times, and for ``z_t(t) = Z e^{jωt}`` one control step adds
``G_t(ω) Z e^{jωt_k}`` to the state exactly. The samples of the steady response to a sinusoid are then
exactly one discrete sinusoid, so the stepped sine's fitted fundamental (:mod:`hyperloop_env.analysis.sweep`)
and :func:`linear_response` are the same number where the plant is linear.

Margins (:func:`loop_margins`): the loop broken at one command (the front actuator's, or the front
damper's), everything else closed; ``control.stability_margins`` (gain and phase) and
``control.disk_margins`` (the balanced disk margin, skew 0: Seiler, Packard & Gahinet, "An
introduction to disk margins", IEEE Control Systems Magazine 40(5), 2020), of ``L = −K P`` in the
negative-feedback convention (the controllers add their own signs: ``u = K y``).
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import control
import numpy as np

from hyperloop_env.envs import tasks
from hyperloop_env.model.compensators import rk4_map
from hyperloop_env.model.kernel_row import drag_force
from hyperloop_env.model.linear import pod_state_space
from hyperloop_env.model.params import ActuatorParams, VehicleParams

__all__ = ["PodLoop", "pod_loop", "rk4_track_map", "linear_response", "loop_margins", "gain_interval",
           "spectral_radius", "LINEAR_OUTPUTS", "EXCITATIONS", "corner_inputs", "MARGIN_CHANNELS"]

#: the commands at which the loop is broken for the margins
MARGIN_CHANNELS = ("act_front", "damp_front")

#: the outputs of the transmissibility, per metre of guideway elevation [SI]
LINEAR_OUTPUTS = ("body_acc_heave", "body_acc_pitch", "body_acc_front", "body_acc_rear", "travel_front",
                  "travel_rear", "air_gap_front", "air_gap_rear", "actuator_force_front", "actuator_force_rear")
#: how the two corners are fed: the real track (the rear sees the front's input L/V later), in phase, in antiphase
EXCITATIONS = ("track", "heave", "pitch")


def corner_inputs(excitation: str, omega_rad_s, delay_s: float) -> np.ndarray:
    """The phasors ``[Z_front, Z_rear]`` per unit of the reference elevation, shape (n_freq, 2).

    ``"track"``: one guideway under both corners, referred to the elevation under the centre of mass
    (the front sees it ``delay_s/2`` earlier, the rear ``delay_s/2`` later; ``delay_s = L/V``);
    ``"heave"``: both corners in phase; ``"pitch"``: the rear in antiphase to the front.
    """
    w = np.atleast_1d(np.asarray(omega_rad_s, dtype=float))
    if excitation == "track":
        return np.stack([np.exp(0.5j * w * delay_s), np.exp(-0.5j * w * delay_s)], axis=-1)
    if excitation == "heave":
        return np.stack([np.ones_like(w), np.ones_like(w)], axis=-1).astype(complex)
    if excitation == "pitch":
        return np.stack([np.ones_like(w), -np.ones_like(w)], axis=-1).astype(complex)
    raise ValueError(f"excitation must be one of {', '.join(EXCITATIONS)}, got {excitation!r}")


def rk4_track_map(Ac, Bt, dt_s: float, substeps: int, omega_rad_s) -> np.ndarray:
    """``G_t(ω)``: what one control step of ``substeps`` RK4 steps adds to the state for ``w(t) = W e^{jωt}``.

    For ``ẋ = A x + B_t w(t)`` one RK4 step of size h with ``M = hA`` is
    ``x+ = T x + G_0 b(t) + G_½ b(t + h/2) + G_1 b(t + h)``, ``b = B_t w``, with
    ``G_0 = h/6 (I + M + M²/2 + M³/4)``, ``G_½ = h/6 (4I + 2M + M²/2)``, ``G_1 = h/6 I`` (their sum is
    h S(M), the held-input map of :func:`~hyperloop_env.model.compensators.rk4_map`). Over the
    control step ``G_t = Σ_j T^{N−1−j} (G_0 + G_½ e^{jωh/2} + G_1 e^{jωh}) B_t e^{jωjh}``.
    Returns shape (n_freq, n, n_w), complex.
    """
    Ac = np.asarray(Ac, float)
    Bt = np.asarray(Bt, float)
    n = Ac.shape[0]
    h = dt_s / substeps
    M = h * Ac
    I = np.eye(n)
    M2 = M @ M
    T = I + M + M2 / 2 + M2 @ M / 6 + M2 @ M2 / 24
    G0 = h / 6 * (I + M + M2 / 2 + M2 @ M / 4) @ Bt
    Gh = h / 6 * (4 * I + 2 * M + M2 / 2) @ Bt
    G1 = h / 6 * Bt
    w = np.atleast_1d(np.asarray(omega_rad_s, dtype=float))
    out = np.zeros((w.size, n, Bt.shape[1]), dtype=complex)
    Tp = [np.linalg.matrix_power(T, substeps - 1 - j) for j in range(substeps)]
    for i, om in enumerate(w):
        Gs = G0 + Gh * np.exp(0.5j * om * h) + G1 * np.exp(1j * om * h)
        out[i] = sum(Tp[j] @ Gs * np.exp(1j * om * j * h) for j in range(substeps))
    return out


@dataclasses.dataclass(frozen=True, eq=False)
class PodLoop:
    """The sampled closed loop of the linear pod and a controller (see the module docstring).

    ``closed``: a discrete ``control.StateSpace`` with inputs ``[e (n_x state injections), z_tf, z_tr]``
    (the track's injection ``G_t(ω) W`` and its value at the sample) and outputs :data:`LINEAR_OUTPUTS`.
    ``Ac, Bt``: the continuous plant and its track input (for :func:`rk4_track_map`).
    """

    closed: control.StateSpace
    Ac: np.ndarray
    Bt: np.ndarray
    n_x: int
    dt_s: float
    substeps: int
    delay_s: float
    plant_u: control.StateSpace
    """the sampled plant from the four commands (action units) to the observation, track inputs left out"""
    controller: control.StateSpace
    """the two corners' controllers from the observation to the four actions"""
    exact: bool = True


def _plant(vehicle: VehicleParams, act: ActuatorParams, speed_m_s: float):
    """Continuous pod: state, A, B_track (2), B_cmd (4: action order, in N), names."""
    lin = pod_state_space(vehicle)
    A8, B8 = np.asarray(lin.A), np.asarray(lin.B)  # inputs [z_tf, z_tr, F_af, F_ar, F_df, F_dr]
    q = vehicle.corner_params
    tau, tau_d = act.time_constant_s, act.damper_time_constant_s
    names = ["z_c", "zdot_c", "theta", "thetadot", "z_pf", "zdot_pf", "z_pr", "zdot_pr", "dV"]
    if tau > 0:
        names += ["F_af", "F_ar"]
    if tau_d > 0:
        names += ["u_df", "u_dr"]
    n = len(names)
    A = np.zeros((n, n))
    A[:8, :8] = A8
    Bt = np.zeros((n, 2))
    Bt[:8] = B8[:, :2]
    Bu = np.zeros((n, 4))  # [F_cmd_f, u_c_f, F_cmd_r, u_c_r] in N
    # the surge speed loop (docs/reference.md §3.5): δV' = −k_v δV − (δD_f + δD_r)/m_tot with the drag's gap
    # dependence δD = −α D_0 (z_p − z_t) (eq. 1b; its speed dependence cancels against the feed-forward), and
    # the propulsion's change −m_tot k_v δV acting H below the centre of mass (eq. 13, pitch)
    D0 = float(drag_force(speed_m_s, q.equilibrium_gap_m, q.levitation))
    alpha = q.levitation.decay_rate_per_m
    m_tot, kv, H, I_t = vehicle.total_mass_kg, vehicle.speed_gain_per_s, vehicle.drag_lever_arm_m, \
        vehicle.pitch_inertia_kg_m2
    iv = 8
    A[iv, iv] = -kv
    A[iv, 4] = A[iv, 6] = alpha * D0 / m_tot
    Bt[iv, 0] = Bt[iv, 1] = -alpha * D0 / m_tot
    A[3, iv] = -H * m_tot * kv / I_t
    for c in range(2):
        fa_col, fd_col = B8[:, 2 + c], B8[:, 4 + c]
        if tau > 0:
            j = names.index("F_af" if c == 0 else "F_ar")
            A[:8, j] = fa_col
            A[j, j] = -1.0 / tau
            Bu[j, 2 * c] = 1.0 / tau
        else:
            Bu[:8, 2 * c] = fa_col
        if tau_d > 0:
            j = names.index("u_df" if c == 0 else "u_dr")
            A[:8, j] = fd_col
            A[j, j] = -1.0 / tau_d
            Bu[j, 2 * c + 1] = 1.0 / tau_d
        else:
            Bu[:8, 2 * c + 1] = fd_col
    return names, A, Bt, Bu


def pod_loop(realisation, vehicle: VehicleParams, actuators: ActuatorParams, control_dt_s: float, substeps: int,
             observe: str, speed_m_s: float) -> PodLoop:
    """Close the linear pod (module docstring) with ``realisation`` (a controller's ``discrete_realisation()``).

    The observation is built channel by channel in the env's order (:func:`hyperloop_env.envs.tasks.observation_labels`);
    the realisation's ``block_indices`` pick each corner's block from it. The on-board velocity estimates
    are not modelled (a controller that reads them is refused).
    """
    names, Ac, Bt, Bu = _plant(vehicle, actuators, speed_m_s)
    n = len(names)
    L2 = 0.5 * vehicle.spacing_m
    Ad, Bd = rk4_map(Ac, Bu, control_dt_s, substeps)
    # discrete state ξ = [x (n), velocities at the previous sample (4), commands of the previous step (4)]
    vel = [names.index(k) for k in ("zdot_c", "thetadot", "zdot_pf", "zdot_pr")]
    nd = n + 8
    A = np.zeros((nd, nd))
    A[:n, :n] = Ad
    for i, j in enumerate(vel):
        A[n + i, j] = 1.0
    B = np.zeros((nd, 4))
    B[:n] = Bd
    B[n + 4:, :] = np.eye(4)
    dt = control_dt_s

    def row(**coef):
        r = np.zeros(nd)
        for k, v in coef.items():
            r[names.index(k)] += v
        return r

    def prev(k):
        r = np.zeros(nd)
        r[n + ["zdot_c", "thetadot", "zdot_pf", "zdot_pr"].index(k)] = 1.0
        return r

    def cmd_prev(i):
        r = np.zeros(nd)
        r[n + 4 + i] = 1.0
        return r

    tau = actuators.time_constant_s
    scale = np.array([actuators.force_limit_N, actuators.damper_force_range_N] * 2)
    chans: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # name -> (row over ξ, row over [z_tf, z_tr])
    zero_t = np.zeros(2)
    for c, (suffix, sgn, zp, vp) in enumerate((("front", 1.0, "z_pf", "zdot_pf"), ("rear", -1.0, "z_pr", "zdot_pr"))):
        et = np.zeros(2)
        et[c] = 1.0
        z_s = row(z_c=1.0, theta=sgn * L2)
        v_s = row(zdot_c=1.0, thetadot=sgn * L2)
        v_s_prev = prev("zdot_c") + sgn * L2 * prev("thetadot")
        acc_s = (v_s - v_s_prev) / dt
        acc_p = (row(**{vp: 1.0}) - prev(vp)) / dt
        force = row(**{("F_af" if c == 0 else "F_ar"): 1.0}) if tau > 0 else cmd_prev(2 * c)  # held command [N]
        chans[f"air_gap_deviation_{suffix}"] = (row(**{zp: 1.0}), -et)
        chans[f"suspension_travel_{suffix}"] = (z_s - row(**{zp: 1.0}), zero_t)
        chans[f"suspension_travel_rate_{suffix}"] = (v_s - row(**{vp: 1.0}), zero_t)
        chans[f"body_acceleration_{suffix}"] = (acc_s, zero_t)
        chans[f"primary_acceleration_{suffix}"] = (acc_p, zero_t)
        chans[f"actuator_force_{suffix}"] = (force, zero_t)
        chans[f"z_p_{suffix}"] = (row(**{zp: 1.0}), zero_t)
        chans[f"zdot_p_{suffix}"] = (row(**{vp: 1.0}), zero_t)
        chans[f"z_s_{suffix}"] = (z_s, zero_t)
        chans[f"zdot_s_{suffix}"] = (v_s, zero_t)
        chans[f"z_t_{suffix}"] = (np.zeros(nd), et)
    chans["pitch_rate"] = (row(thetadot=1.0), zero_t)
    chans["speed_deviation"] = (row(dV=1.0), zero_t)
    labels = [k for k, _ in tasks.observation_labels(2, observe == "state")]
    idx = np.asarray(realisation.block_indices)
    used = sorted(set(idx.ravel().tolist()))
    missing = [labels[i] for i in used if labels[i] not in chans]
    if missing:
        raise ValueError(f"the linear pod does not model the observation channel(s) {missing} this controller reads")
    Cy = np.array([chans[k][0] if k in chans else np.zeros(nd) for k in labels])
    Dy = np.array([chans[k][1] if k in chans else zero_t for k in labels])
    # the controller: one corner's filter per corner, from the full observation to the four actions
    K1 = realisation.linear_system()
    Ak, Bk1, Ck, Dk1 = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (K1.A, K1.B, K1.C, K1.D))
    nk = Ak.shape[0] if K1.nstates else 0
    nb = idx.shape[1]
    Ak, Bk1, Ck = (Ak.reshape(nk, nk), Bk1.reshape(nk, nb), Ck.reshape(2, nk))
    Dk1 = Dk1.reshape(2, nb)
    ny = len(labels)
    AK = np.zeros((2 * nk, 2 * nk))
    BK = np.zeros((2 * nk, ny))
    CK = np.zeros((4, 2 * nk))
    DK = np.zeros((4, ny))
    for c in range(2):
        sl = slice(c * nk, (c + 1) * nk)
        AK[sl, sl] = Ak
        CK[2 * c:2 * c + 2, sl] = Ck
        for j, col in enumerate(idx[c]):
            BK[sl, col] += Bk1[:, j]
            DK[2 * c:2 * c + 2, col] += Dk1[:, j]
    Bu_a = B * scale  # the commands in action units
    # outputs of the transmissibility
    out = {
        "body_acc_heave": ((row(zdot_c=1.0) - prev("zdot_c")) / dt, zero_t),
        "body_acc_pitch": ((row(thetadot=1.0) - prev("thetadot")) / dt, zero_t),
        "body_acc_front": (chans["body_acceleration_front"][0], zero_t),
        "body_acc_rear": (chans["body_acceleration_rear"][0], zero_t),
        "travel_front": chans["suspension_travel_front"],
        "travel_rear": chans["suspension_travel_rear"],
        "air_gap_front": chans["air_gap_deviation_front"],
        "air_gap_rear": chans["air_gap_deviation_rear"],
        "actuator_force_front": chans["actuator_force_front"],
        "actuator_force_rear": chans["actuator_force_rear"],
    }
    Cz = np.array([out[k][0] for k in LINEAR_OUTPUTS])
    Dz = np.array([out[k][1] for k in LINEAR_OUTPUTS])
    # closed loop: u = CK q + DK y, y = Cy ξ + Dy w; inputs [e (injection into x), w (track at the sample)]
    ncl = nd + 2 * nk
    Acl = np.zeros((ncl, ncl))
    Acl[:nd, :nd] = A + Bu_a @ DK @ Cy
    Acl[:nd, nd:] = Bu_a @ CK
    Acl[nd:, :nd] = BK @ Cy
    Acl[nd:, nd:] = AK
    Bcl = np.zeros((ncl, n + 2))
    Bcl[:n, :n] = np.eye(n)
    Bcl[:nd, n:] = Bu_a @ DK @ Dy
    Bcl[nd:, n:] = BK @ Dy
    Ccl = np.hstack([Cz, np.zeros((Cz.shape[0], 2 * nk))])
    Dcl = np.hstack([np.zeros((Cz.shape[0], n)), Dz])
    closed = control.ss(Acl, Bcl, Ccl, Dcl, dt, inputs=[f"e_{k}" for k in names] + ["z_tf", "z_tr"],
                        outputs=list(LINEAR_OUTPUTS), name="pod_closed_loop")
    plant_u = control.ss(A, Bu_a, Cy, np.zeros((ny, 4)), dt, outputs=labels,
                         inputs=["act_front", "damp_front", "act_rear", "damp_rear"], name="sampled_pod")
    ctrl = control.ss(AK, BK, CK, DK, dt, inputs=labels, outputs=["act_front", "damp_front", "act_rear", "damp_rear"],
                      name="controller") if nk else control.ss([], [], [], DK, dt, inputs=labels,
                                                               outputs=["act_front", "damp_front", "act_rear",
                                                                        "damp_rear"], name="controller")
    return PodLoop(closed, Ac, Bt, n, dt, int(substeps), vehicle.spacing_m / speed_m_s, plant_u, ctrl,
                   bool(getattr(realisation, "exact", True)))


def linear_response(loop: PodLoop, frequencies_hz, excitation: str = "track") -> np.ndarray:
    """Complex transmissibility of each output of :data:`LINEAR_OUTPUTS` per metre of reference elevation.

    Shape (n_freq, n_outputs). ``excitation`` as in :func:`corner_inputs` (``"track"``: referred to the
    elevation under the centre of mass, as the stepped sine's).
    """
    f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    w = 2 * np.pi * f
    W = corner_inputs(excitation, w, loop.delay_s)
    Gt = rk4_track_map(loop.Ac, loop.Bt, loop.dt_s, loop.substeps, w)  # (nf, n, 2)
    H = loop.closed(np.exp(1j * w * loop.dt_s))  # (n_out, n_in, nf)
    H = np.moveaxis(np.asarray(H).reshape(len(LINEAR_OUTPUTS), loop.n_x + 2, f.size), -1, 0)
    drive = np.concatenate([np.einsum("fij,fj->fi", Gt, W), W], axis=1)  # (nf, n_x + 2)
    return np.einsum("foi,fi->fo", H, drive)


def loop_margins(loop: PodLoop, channel: str = "act_front", n_points: int = 3000) -> dict:
    """Gain, phase and disk margins of the loop broken at the command ``channel`` (the others closed).

    Returns the exact gain interval (:func:`gain_interval`: ``gain_margin_up_db``, ``gain_margin_down_db``),
    python-control's classical margins (``classical_gain_margin_db``, ``classical_phase_margin_deg`` and
    their crossovers, from ``control.stability_margins``; see :func:`gain_interval` for when its gain
    margin is not the one that matters) and the balanced disk margin (``disk_margin`` α, with its
    ``disk_gain_margin_db`` and ``disk_phase_margin_deg``, ``control.disk_margins``, skew 0); inf where
    nothing is fed back (passive).
    """
    P, K = loop.plant_u, loop.controller
    chans = list(P.input_labels)
    if channel not in chans:
        raise ValueError(f"channel must be one of {chans}, got {channel!r}")
    i = chans.index(channel)
    # close the other commands: the plant from command i to y with u_j = (K y)_j for j != i
    Ap, Bp, Cp = (np.asarray(m) for m in (P.A, P.B, P.C))
    Akc, Bkc, Ckc, Dkc = (np.asarray(m) for m in (K.A, K.B, K.C, K.D))
    nk = Akc.shape[0] if K.nstates else 0
    others = [j for j in range(4) if j != i]
    Bo = Bp[:, others]
    Co, Do = (Ckc[others] if nk else np.zeros((3, 0))), Dkc[others]
    np_ = Ap.shape[0]
    A = np.zeros((np_ + nk, np_ + nk))
    A[:np_, :np_] = Ap + Bo @ Do @ Cp
    if nk:
        A[:np_, np_:] = Bo @ Co
        A[np_:, :np_] = Bkc @ Cp
        A[np_:, np_:] = Akc
    B = np.zeros((np_ + nk, 1))
    B[:np_, 0] = Bp[:, i]
    # the controller's output i, negated (negative-feedback convention): L = −K_i y
    C = np.zeros((1, np_ + nk))
    C[0, :np_] = -(Dkc[i] @ Cp)
    if nk:
        C[0, np_:] = -Ckc[i]
    Lz = control.ss(A, B, C, np.zeros((1, 1)), loop.dt_s)
    nyq = math.pi / loop.dt_s
    omega = np.geomspace(2 * np.pi * 1e-4, nyq * 0.999, n_points)  # from 0.1 mHz: the slowest filter modes
    up, down = gain_interval(loop, i)
    out = {"channel": channel, "stable": bool(spectral_radius(loop, i, 1.0) < 1.0),
           "gain_margin_up_db": up, "gain_margin_down_db": down}
    nan = math.nan
    if not out["stable"]:  # margins of an unstable loop say nothing
        return {**out, "classical_gain_margin_db": nan, "classical_phase_margin_deg": nan, "gain_crossover_hz": nan,
                "phase_crossover_hz": nan, "disk_margin": nan, "disk_gain_margin_db": nan,
                "disk_phase_margin_deg": nan}
    if not np.any(C):  # a zero loop (passive): nothing is fed back
        return {**out, "classical_gain_margin_db": math.inf, "classical_phase_margin_deg": math.inf,
                "gain_crossover_hz": math.nan, "phase_crossover_hz": math.nan, "disk_margin": math.inf,
                "disk_gain_margin_db": math.inf, "disk_phase_margin_deg": math.inf}
    with warnings.catch_warnings():  # its notice that it falls back to the frequency-response method
        warnings.filterwarnings("ignore", message="stability_margins: Falling back", category=UserWarning)
        gm, pm, _sm, wpc, wgc, _wms = control.stability_margins(Lz)
    dm, dgm, dpm = control.disk_margins(Lz, omega, skew=0.0)
    return {**out, "classical_gain_margin_db": float(20 * np.log10(gm)) if np.isfinite(gm) and gm > 0 else math.inf,
            "classical_phase_margin_deg": float(pm) if np.isfinite(pm) else math.inf,
            "gain_crossover_hz": float(wgc) / (2 * np.pi) if np.isfinite(wgc) else math.nan,
            "phase_crossover_hz": float(wpc) / (2 * np.pi) if np.isfinite(wpc) else math.nan,
            "disk_margin": float(dm), "disk_gain_margin_db": float(dgm) if np.isfinite(dgm) else math.inf,
            "disk_phase_margin_deg": float(dpm)}


def spectral_radius(loop: PodLoop, channel: int, gain: float) -> float:
    """Largest |eigenvalue| of the closed loop with command ``channel`` scaled by ``gain``."""
    P, K = loop.plant_u, loop.controller
    Ap, Bp, Cp = (np.asarray(m) for m in (P.A, P.B, P.C))
    Dk = np.asarray(K.D)
    G = np.ones(Bp.shape[1])
    G[channel] = gain
    BG = Bp * G
    if K.nstates:
        Ak, Bk, Ck = (np.asarray(m) for m in (K.A, K.B, K.C))
        A = np.block([[Ap + BG @ Dk @ Cp, BG @ Ck], [Bk @ Cp, Ak]])
    else:
        A = Ap + BG @ Dk @ Cp
    return float(np.abs(np.linalg.eigvals(A)).max())


#: the gain interval is searched to ±60 dB
MAX_GAIN_DB = 60.0


def gain_interval(loop: PodLoop, channel: int) -> tuple[float, float]:
    """The exact gain margins [dB] of one command: how far its gain may rise (and fall) before the loop is unstable.

    By the closed loop's eigenvalues (a scan on a 0.5 dB grid, then bisection to 0.001 dB), so it needs
    no reading of the Nyquist plot: ``control.stability_margins`` reports the crossing of the negative
    real axis nearest to 1, which need not be the one that destabilises a loop whose controller (or,
    with the other commands closed, plant) is itself unstable. ``inf`` beyond ±60 dB; NaN when the
    nominal linear loop is itself unstable (no margin to speak of).
    """
    def unstable(db):
        return spectral_radius(loop, channel, 10 ** (db / 20)) >= 1.0

    if unstable(0.0):
        return math.nan, math.nan
    res = []
    for sign in (1.0, -1.0):
        grid = np.arange(0.5, MAX_GAIN_DB + 1e-9, 0.5)
        hit = next((g for g in grid if unstable(sign * g)), None)
        if hit is None:
            res.append(math.inf)
            continue
        lo, hi = hit - 0.5, hit
        while hi - lo > 0.001:
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if unstable(sign * mid) else (mid, hi)
        res.append(float(lo))
    return res[0], res[1]
