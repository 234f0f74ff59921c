"""Equations of motion (physics.py) against the paper, the linear models and a reference integrator.

Numbers: paper section 2.3 (printed digits) and docs/reference.md §2 (independent computation).
"""

import dataclasses

import control
import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from hyperloop_env.model import physics, stepping
from hyperloop_env.model import track
from hyperloop_env.model.params import ActuatorParams, QuarterParams, VehicleParams

V0 = 150.0  # m/s, paper section 4
DT = 0.005  # control step [s]
NSUB = 4  # RK4 substeps per control step

IDEAL = ActuatorParams(mode="ideal")
PHYSICAL = ActuatorParams()  # the default mode


def _pairs(values):
    """Complex numbers as (re, im) sorted by real part (descending), then imaginary part (descending)."""
    return sorted(((float(np.real(v)), float(np.imag(v))) for v in values), key=lambda p: (-p[0], -p[1]))


def _match_multiset(actual, expected, rtol):
    """Every expected value is matched by a distinct actual value within rtol (relative to |expected|)."""
    remaining = list(actual)
    assert len(remaining) == len(expected)
    for e in expected:
        dist = [abs(a - e) for a in remaining]
        i = int(np.argmin(dist))
        assert dist[i] <= rtol * abs(e), f"no match for {e}: nearest {remaining[i]}"
        remaining.pop(i)


def simulate_quarter(p, trk, n_steps, actions=None, speed=V0, position=0.0):
    """Fixed-step compiled simulation of one quarter; returns the (n_steps, n_signals) signal history."""
    states = np.zeros((1, 5))
    pos = np.array([position])
    out = np.empty((n_steps, physics.n_signals(1)))
    for k in range(n_steps):
        a = np.zeros((1, 2)) if actions is None else actions[k][None]
        states, pos, sig = stepping.quarter_step(states, pos, speed, a, p, trk, DT, NSUB)
        out[k] = sig[0]
    return out


def simulate_pod(p, trk, n_steps, actions=None, speed=V0):
    states = np.zeros((1, 12))
    states[0, 1] = speed
    out = np.empty((n_steps, physics.n_signals(2)))
    for k in range(n_steps):
        a = np.zeros((1, 4)) if actions is None else actions[k][None]
        states, sig = stepping.pod_step(states, speed, 0.0, a, p, trk, DT, NSUB)
        out[k] = sig[0]
    return out


# ---------------------------------------------------------------------------
# Poles, zeros, damping (paper section 2.3)


def test_passive_poles_paper_digits():
    poles = _pairs(np.linalg.eigvals(physics.quarter_state_space().A))
    paper = [(-3.54, 19.2), (-3.54, -19.2), (-23.6, 0.0), (-1015.4, 0.0)]
    for (re, im), (pre, pim) in zip(poles, paper):
        # half a unit in the last printed digit
        assert abs(re - pre) <= (0.005 if pre == -3.54 else 0.05)
        assert abs(im - pim) <= 0.05


def test_passive_poles_reference_values():
    poles = np.linalg.eigvals(physics.quarter_state_space().A)
    ref = [-3.5355 + 19.1502j, -3.5355 - 19.1502j, -23.5847, -1015.3821]
    _match_multiset(poles, ref, rtol=1e-5)


def test_zeros_paper_and_reference():
    G_p, G_s = physics.quarter_transfer_functions()
    zp = _pairs(G_p.zeros())
    zs = _pairs(G_s.zeros())
    assert len(zp) == 2 and len(zs) == 1
    # paper: -19 +- 15.9j ; -16.1
    assert abs(zp[0][0] - (-19.0)) <= 0.5 and abs(abs(zp[0][1]) - 15.9) <= 0.05
    assert abs(zs[0][0] - (-16.1)) <= 0.05 and zs[0][1] == 0.0
    # docs/reference.md §2: -19.0189 +- 15.8584j ; -16.1210
    _match_multiset(G_p.zeros(), [-19.0189 + 15.8584j, -19.0189 - 15.8584j], rtol=1e-5)
    _match_multiset(G_s.zeros(), [-16.1210], rtol=1e-5)


def test_damping_ratio_and_natural_frequency():
    wn, zeta, poles = control.damp(physics.quarter_state_space(), doprint=False)
    i = int(np.argmin(zeta))
    assert round(zeta[i], 3) == 0.182  # paper
    assert zeta[i] == pytest.approx(0.1816, abs=5e-5)  # docs/reference.md §2
    assert wn[i] / (2 * np.pi) == pytest.approx(3.10, abs=5e-3)


def test_transfer_functions_match_state_space():
    G_p, G_s = physics.quarter_transfer_functions()
    ss = physics.quarter_state_space()
    _match_multiset(G_p.poles(), np.linalg.eigvals(ss.A), rtol=1e-9)
    _match_multiset(G_s.poles(), np.linalg.eigvals(ss.A), rtol=1e-9)
    assert control.dcgain(G_p) == pytest.approx(1.0, rel=1e-12)
    assert control.dcgain(G_s) == pytest.approx(1.0, rel=1e-12)
    ss_p, ss_s = ss[0, 0], ss[1, 0]  # z_t -> z_p, z_t -> z_s
    assert control.dcgain(ss_p) == pytest.approx(1.0, rel=1e-12)
    assert control.dcgain(ss_s) == pytest.approx(1.0, rel=1e-12)
    for f_hz in (0.1, 1.0, 3.1, 10.0, 50.0, 300.0):
        s = 2j * np.pi * f_hz
        assert G_p(s) == pytest.approx(complex(ss_p(s)), rel=1e-9)
        assert G_s(s) == pytest.approx(complex(ss_s(s)), rel=1e-9)


def test_uncertainty_corners_stay_stable():
    """Section 2.3, Fig. 7: +-20 % on m_p, m_s, Lambda_L never destabilises the passive suspension."""
    q = QuarterParams()
    for fp in (0.8, 1.2):
        for fs in (0.8, 1.2):
            for fl in (0.8, 1.2):
                A = physics.quarter_state_space(q.scaled(fp, fs, fl)).A
                assert np.max(np.linalg.eigvals(A).real) < 0


# ---------------------------------------------------------------------------
# Numerical linearisation of the nonlinear models = the linear models (docs/reference.md §3.1)


def _assert_rel_close(num, ref, rtol=1e-6):
    num, ref = np.asarray(num), np.asarray(ref)
    assert num.shape == ref.shape
    nz = ref != 0
    rel = np.abs(num - ref)[nz] / np.abs(ref)[nz]
    assert rel.max(initial=0.0) < rtol, f"max relative error {rel.max():.3g}"
    scale = np.abs(ref).max()
    assert np.abs(num[~nz]).max(initial=0.0) < rtol * 1e-3 * scale


def _quarter_jacobian(q, act):
    p = physics.quarter_param_vector(q, act)
    flat = track.flat()

    def f(y, trk=flat, u_d=0.0, F=0.0):
        return stepping.quarter_derivative(y, 0.0, q.nominal_speed_m_s, F, u_d, p, trk)

    steps = [1e-7, 1e-5, 1e-7, 1e-5, 1e-2]  # m, m/s, m, m/s, N
    A = np.empty((5, 5))
    for j, h in enumerate(steps):
        e = np.zeros(5)
        e[j] = h
        A[:, j] = (f(e) - f(-e)) / (2 * h)
    zero = np.zeros(5)
    eps = 1e-7  # track: amplitude of a step far behind the corner
    b_track = (f(zero, track.step(eps, -100.0)) - f(zero, track.step(-eps, -100.0))) / (2 * eps)
    b_damp = (f(zero, u_d=1.0) - f(zero, u_d=-1.0)) / 2.0
    # the actuator force is state 4 (ideal mode: applied as commanded)
    B = np.column_stack([b_track, A[:, 4], b_damp])
    return A, B


@pytest.mark.parametrize("balance", ["table2", "weight"])
def test_quarter_linearisation_equals_state_space(balance):
    q = QuarterParams(balance=balance)
    A, B = _quarter_jacobian(q, IDEAL)
    ss = physics.quarter_state_space(q)
    _assert_rel_close(A[:4, :4], ss.A)
    _assert_rel_close(B[:4], ss.B)
    # the zero state is the equilibrium (to round-off of F_L(h0) - W_q ~ 1e-12 N)
    d0 = stepping.quarter_derivative(np.zeros(5), 0.0, V0, 0.0, 0.0, physics.quarter_param_vector(q), track.flat())
    assert np.abs(d0[1]) * q.primary_mass_kg < 1e-9 and np.all(d0[[0, 2, 3, 4]] == 0.0)


def test_physical_damper_cannot_push_at_rest():
    """A dissipative damper has no force at zero relative velocity, whatever it is told."""
    q = QuarterParams()
    A, B = _quarter_jacobian(q, PHYSICAL)
    ss = physics.quarter_state_space(q)
    _assert_rel_close(A[:4, :4], ss.A)  # the passive part is unchanged
    assert np.all(B[:, 2] == 0.0)
    assert A[4, 4] == pytest.approx(-1.0 / PHYSICAL.time_constant_s)  # actuator lag


def _pod_jacobian(v, act):
    p = physics.pod_param_vector(v, act)
    flat = track.flat()
    y0 = np.zeros(12)
    y0[1] = v.corner.nominal_speed_m_s

    def f(y, trk=flat, u_d=(0.0, 0.0)):
        return stepping.pod_derivative(y, v.corner.nominal_speed_m_s, 0.0, (0.0, 0.0), u_d, p, trk)

    steps = [1e-3, 1e-4, 1e-7, 1e-5, 1e-7, 1e-5, 1e-7, 1e-5, 1e-7, 1e-5, 1e-2, 1e-2]
    J = np.empty((12, 12))
    for j, h in enumerate(steps):
        e = np.zeros(12)
        e[j] = h
        J[:, j] = (f(y0 + e) - f(y0 - e)) / (2 * h)
    eps = 1e-7
    # X = 0: the front corner is at +L/2, the rear at -L/2; a step at x = 0 is under the front only
    b_front = (f(y0, track.step(eps, 0.0)) - f(y0, track.step(-eps, 0.0))) / (2 * eps)
    b_both = (f(y0, track.step(eps, -100.0)) - f(y0, track.step(-eps, -100.0))) / (2 * eps)
    b_df = (f(y0, u_d=(1.0, 0.0)) - f(y0, u_d=(-1.0, 0.0))) / 2.0
    b_dr = (f(y0, u_d=(0.0, 1.0)) - f(y0, u_d=(0.0, -1.0))) / 2.0
    B = np.column_stack([b_front, b_both - b_front, J[:, 10], J[:, 11], b_df, b_dr])
    return J, B


@pytest.mark.parametrize("balance", ["table2", "weight"])
def test_pod_linearisation_equals_state_space(balance):
    v = VehicleParams(corner=QuarterParams(balance=balance))
    J, B = _pod_jacobian(v, IDEAL)
    ss = physics.pod_state_space(v)
    vert = [2, 3, 4, 5, 6, 7, 8, 9]  # the vertical subset of POD_STATE
    _assert_rel_close(J[np.ix_(vert, vert)], ss.A)
    _assert_rel_close(B[vert], ss.B)


def test_pod_corners_are_two_quarters():
    """With L = 2 sqrt(I/m) the pod's poles are the quarter's, each twice (docs/reference.md §3.3)."""
    quarter = np.linalg.eigvals(physics.quarter_state_space().A)
    # without the drag lever the decoupling is exact
    v0 = VehicleParams(drag_lever_arm_m=0.0)
    _match_multiset(np.linalg.eigvals(physics.pod_state_space(v0).A), np.repeat(quarter, 2), rtol=1e-9)
    # the drag's pitch moment (H = 0.3 m) perturbs them by far less than a part per million
    _match_multiset(np.linalg.eigvals(physics.pod_state_space().A), np.repeat(quarter, 2), rtol=1e-6)
    # and another spacing really couples them (so the check above is not vacuous)
    v1 = VehicleParams(suspension_spacing_m=1.5, drag_lever_arm_m=0.0)
    with pytest.raises(AssertionError):
        _match_multiset(np.linalg.eigvals(physics.pod_state_space(v1).A), np.repeat(quarter, 2), rtol=1e-3)


# ---------------------------------------------------------------------------
# Step responses (section 2.2, Fig. 6)


def _expm_step(A, b, c, t):
    """Unit-step response y = c A^-1 (e^{At} - I) b, independent of python-control."""
    Ainv_b = np.linalg.solve(A, b)
    return np.array([c @ (scipy.linalg.expm(A * tk) @ Ainv_b - Ainv_b) for tk in t])


def test_linear_step_response_matches_python_control():
    ss = physics.quarter_state_space()
    t = np.arange(0.0, 1.0 + 1e-12, DT)
    fr = control.forced_response(ss[:, 0], t, np.ones_like(t))
    sr = control.step_response(ss, t, input=0)
    for out in (0, 1):  # z_p, z_s
        ref = _expm_step(ss.A, ss.B[:, 0], ss.C[out], t)
        np.testing.assert_allclose(fr.outputs[out], ref, atol=1e-9)
        np.testing.assert_allclose(np.squeeze(sr.outputs[out, 0]), ref, atol=1e-9)
    # eq. 11/12 give the same response
    G_p, G_s = physics.quarter_transfer_functions()
    np.testing.assert_allclose(control.step_response(G_p, t).outputs, fr.outputs[0], atol=1e-8)
    np.testing.assert_allclose(control.step_response(G_s, t).outputs, fr.outputs[1], atol=1e-8)


def test_passive_step_overshoot():
    ss = physics.quarter_state_space()
    t = np.arange(0.0, 2.0 + 1e-12, 1e-3)
    y = control.forced_response(ss[:, 0], t, np.ones_like(t)).outputs
    z_p, z_s = y[0], y[1]
    assert (z_s.max() - 1.0) * 100 == pytest.approx(71.0, abs=1.0)
    assert (z_p.max() - 1.0) * 100 == pytest.approx(52.0, abs=1.0)
    assert t[np.argmax(z_s)] == pytest.approx(0.15, abs=0.01)
    assert t[np.argmax(z_p)] == pytest.approx(0.13, abs=0.01)
    assert t[np.argmax(z_p)] < t[np.argmax(z_s)]  # "its response is delayed with respect to a primary"


def test_compiled_linear_step_matches_forced_response():
    ss = physics.quarter_state_space()
    n = 300
    t = DT * np.arange(n + 1)
    ref = control.forced_response(ss[:, 0], t, np.ones_like(t)).outputs
    sig = simulate_quarter(physics.quarter_param_vector(linear=True), track.step(1.0, 0.0), n)
    final = 1.0
    assert np.abs(sig[:, physics.S_PRIM_Z] - ref[0, 1:]).max() < 1e-3 * final
    assert np.abs(sig[:, physics.S_BODY_Z] - ref[1, 1:]).max() < 1e-3 * final
    np.testing.assert_array_equal(sig[:, physics.S_TRACK], 1.0)


def test_compiled_linear_bump_matches_forced_response():
    """A smooth input: the 5 mm bump through the linear compiled model vs the exact discretisation."""
    ss = physics.quarter_state_space()
    n = 200
    bump = track.bump()
    t_fine = np.arange(0.0, n * DT + 1e-12, 1e-4)
    ref = control.forced_response(ss[:, 0], t_fine, bump.elevation(V0 * t_fine)).outputs
    sig = simulate_quarter(physics.quarter_param_vector(linear=True), bump, n)
    idx = np.rint(DT * np.arange(1, n + 1) / 1e-4).astype(int)
    peak = np.abs(ref[1]).max()
    assert np.abs(sig[:, physics.S_BODY_Z] - ref[1, idx]).max() < 1e-3 * peak


# ---------------------------------------------------------------------------
# Integrator accuracy vs solve_ivp (5 mm bump at 150 m/s)

T_BUMP = 0.6
N_BUMP = int(round(T_BUMP / DT))
_IVP = dict(method="DOP853", rtol=1e-10, atol=1e-12, max_step=1e-3)


@pytest.mark.parametrize("act", [IDEAL, PHYSICAL], ids=["ideal", "physical"])
def test_quarter_rk4_matches_solve_ivp(act):
    p = physics.quarter_param_vector(act=act)
    bump = track.bump()
    acc = simulate_quarter(p, bump, N_BUMP)[:, physics.S_BODY_ACC]
    t_eval = DT * np.arange(1, N_BUMP + 1)

    def rhs(t, y):
        return stepping.quarter_derivative(y, V0 * t, V0, 0.0, 0.0, p, bump)

    sol = solve_ivp(rhs, (0.0, T_BUMP), np.zeros(5), t_eval=t_eval, **_IVP)
    assert sol.success
    # the kernel reports the mean acceleration over each control step: Δv/dt
    ref = np.diff(np.concatenate([[0.0], sol.y[3]])) / DT
    peak = np.abs(ref).max()
    assert peak > 1.0  # m/s^2: the bump really excites the body
    assert np.abs(acc - ref).max() < 1e-2 * peak  # measured 2.3e-5


@pytest.mark.parametrize("act", [IDEAL, PHYSICAL], ids=["ideal", "physical"])
def test_pod_rk4_matches_solve_ivp(act):
    v = VehicleParams()
    p = physics.pod_param_vector(v, act)
    bump = track.bump()
    sig = simulate_pod(p, bump, N_BUMP)
    o = physics.N_CSIG
    acc = np.column_stack([sig[:, physics.S_BODY_ACC], sig[:, o + physics.S_BODY_ACC], sig[:, 2 * o + 4]])
    t_eval = DT * np.arange(1, N_BUMP + 1)
    y0 = np.zeros(12)
    y0[1] = V0

    def rhs(t, y):
        return stepping.pod_derivative(y, V0, 0.0, (0.0, 0.0), (0.0, 0.0), p, bump)

    sol = solve_ivp(rhs, (0.0, T_BUMP), y0, t_eval=t_eval, **_IVP)
    assert sol.success
    half = 0.5 * v.spacing_m
    # mean accelerations over each control step (Δv/dt) of the front and rear body corners and the heave
    vel = np.column_stack([sol.y[3] + half * sol.y[5], sol.y[3] - half * sol.y[5], sol.y[3]])
    ref = np.diff(np.vstack([np.zeros((1, 3)), vel]), axis=0) / DT
    peak = np.abs(ref).max(axis=0)
    assert np.all(peak > 1.0)
    assert np.all(np.abs(acc - ref).max(axis=0) < 1e-2 * peak)  # measured 9.3e-5 (front), 7.5e-5 (rear)
    # pitch stays below the paper's 0.04 deg (section 4, Fig. 20, passive)
    assert np.degrees(np.abs(sol.y[4]).max()) < 0.04


# ---------------------------------------------------------------------------
# Zero action is exactly passive; actuator and damper behaviour


def test_zero_action_is_passive_quarter():
    bump = track.bump()
    ideal = simulate_quarter(physics.quarter_param_vector(act=IDEAL), bump, 200)
    phys = simulate_quarter(physics.quarter_param_vector(act=PHYSICAL), bump, 200)
    np.testing.assert_allclose(phys, ideal, rtol=0, atol=1e-12)
    assert np.abs(ideal[:, physics.S_BODY_Z]).max() > 1e-3  # the bump moved the body
    # and it is the Table 2 damper: damper force = b_s (z_s' - z_p')
    np.testing.assert_allclose(ideal[:, physics.S_DAMP], 5.04e4 * ideal[:, physics.S_TRAVEL_RATE], rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(ideal[:, physics.S_ACT], 0.0)


def test_zero_action_is_passive_pod():
    bump = track.bump()
    ideal = simulate_pod(physics.pod_param_vector(act=IDEAL), bump, 200)
    phys = simulate_pod(physics.pod_param_vector(act=PHYSICAL), bump, 200)
    np.testing.assert_allclose(phys, ideal, rtol=0, atol=1e-12)
    assert np.abs(ideal[:, 2 * physics.N_CSIG]).max() > 1e-5  # pitch moved


def test_physical_damper_only_dissipates():
    """Physical mode: whatever the command, the damper force opposes the relative motion, c in [c_min, c_max]."""
    rng = np.random.default_rng(0)
    n = 200
    actions = np.column_stack([np.zeros(n), rng.uniform(-1, 1, n)])
    sig = simulate_quarter(physics.quarter_param_vector(act=PHYSICAL), track.bump(), n, actions=actions)
    v_rel = sig[:, physics.S_TRAVEL_RATE]
    F_b = sig[:, physics.S_DAMP]
    moving = np.abs(v_rel) > 1e-6
    c = F_b[moving] / v_rel[moving]
    assert np.all(c >= PHYSICAL.damper_min_N_s_per_m * (1 - 1e-9))
    assert np.all(c <= PHYSICAL.damper_max_N_s_per_m * (1 + 1e-9))


def test_actuator_limits_and_lag():
    flat = track.flat()
    full = np.tile([2.0, 0.0], (40, 1))  # clipped to +1
    ideal = simulate_quarter(physics.quarter_param_vector(act=IDEAL), flat, 40, actions=full)
    np.testing.assert_array_equal(ideal[:, physics.S_ACT], IDEAL.ideal_force_limit_N)
    phys = simulate_quarter(physics.quarter_param_vector(act=PHYSICAL), flat, 40, actions=full)
    F = phys[:, physics.S_ACT]
    tau = PHYSICAL.time_constant_s
    t = DT * np.arange(1, 41)
    np.testing.assert_allclose(F, PHYSICAL.physical_force_limit_N * (1 - np.exp(-t / tau)), rtol=1e-4)  # RK4 of the lag


# ---------------------------------------------------------------------------
# Signals, batches and input checks


def test_quarter_signals_consistent():
    q = QuarterParams()
    bump = track.bump()
    sig = simulate_quarter(physics.quarter_param_vector(q), bump, 60)
    x = sig[:, physics.N_CSIG + 3]
    np.testing.assert_allclose(x, V0 * DT * np.arange(1, 61), rtol=1e-12)
    np.testing.assert_allclose(sig[:, physics.S_TRACK], bump.elevation(x), atol=1e-15)
    gap = q.equilibrium_gap_m + sig[:, physics.S_PRIM_Z] - sig[:, physics.S_TRACK]
    np.testing.assert_allclose(sig[:, physics.S_GAP], gap, atol=1e-15)
    np.testing.assert_allclose(sig[:, physics.S_TRAVEL], sig[:, physics.S_BODY_Z] - sig[:, physics.S_PRIM_Z], atol=1e-15)


def test_pod_track_signal_is_the_elevation():
    v = VehicleParams()
    bump = track.bump()
    sig = simulate_pod(physics.pod_param_vector(v), bump, 40)
    x = sig[:, 2 * physics.N_CSIG + 3]
    np.testing.assert_allclose(sig[:, physics.S_TRACK], bump.elevation(x + v.spacing_m / 2), atol=1e-12)


def test_pod_gap_and_corner_geometry():
    v = VehicleParams()
    q = v.corner_params
    bump = track.bump()
    sig = simulate_pod(physics.pod_param_vector(v), bump, 60)
    o = physics.N_CSIG
    x = sig[:, 2 * o + 3]
    half = v.spacing_m / 2
    for c, sgn in ((0, 1.0), (1, -1.0)):
        z_t = bump.elevation(x + sgn * half)
        gap = q.equilibrium_gap_m + sig[:, c * o + physics.S_PRIM_Z] - z_t
        np.testing.assert_allclose(sig[:, c * o + physics.S_GAP], gap, atol=1e-12)
    # the body corners span the pitch: z_sf - z_sr = L theta
    np.testing.assert_allclose(sig[:, physics.S_BODY_Z] - sig[:, o + physics.S_BODY_Z],
                               v.spacing_m * sig[:, 2 * o], atol=1e-15)


def test_batch_equals_single_runs():
    qs = [QuarterParams(), QuarterParams(balance="weight"), QuarterParams().scaled(1.2, 0.8, 1.2)]
    params = np.stack([physics.quarter_param_vector(q) for q in qs])
    tracks = [track.bump(), track.bump(3e-3), track.step(1e-3, 5.0)]
    states = np.zeros((3, 5))
    pos = np.zeros(3)
    for _ in range(50):
        states, pos, sig = stepping.quarter_step(states, pos, V0, np.zeros((3, 2)), params, tracks, DT, NSUB)
    for i in range(3):
        single = simulate_quarter(params[i], tracks[i], 50)
        np.testing.assert_array_equal(sig[i], single[-1])


@pytest.mark.parametrize("what", ["state", "action"])
def test_nan_inputs_raise(what):
    p = physics.quarter_param_vector()
    s = np.zeros((1, 5))
    a = np.zeros((1, 2))
    (s if what == "state" else a)[0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        stepping.quarter_step(s, 0.0, V0, a, p, track.flat(), DT, NSUB)
    pp = physics.pod_param_vector()
    s = np.zeros((1, 12))
    s[0, 1] = V0
    a = np.zeros((1, 4))
    (s if what == "state" else a)[0, 2] = np.inf if what == "state" else np.nan
    with pytest.raises(ValueError, match="NaN or inf"):
        stepping.pod_step(s, V0, 0.0, a, pp, track.flat(), DT, NSUB)


def test_track_count_must_match_batch():
    p = physics.quarter_param_vector()
    with pytest.raises(ValueError, match="tracks"):
        stepping.quarter_step(np.zeros((2, 5)), np.zeros(2), V0, np.zeros((2, 2)), p, [track.flat()], DT, NSUB)


def test_nonlinear_force_is_lift_minus_static_load():
    q = QuarterParams()
    p = physics.quarter_param_vector(q, IDEAL)
    z_p = 2e-3  # primary up 2 mm, body held at the same height: only the magnets act
    y = np.array([z_p, 0.0, z_p, 0.0, 0.0])
    d = stepping.quarter_derivative(y, 0.0, V0, 0.0, 0.0, p, track.flat())
    lift = physics.lift_force(V0, q.equilibrium_gap_m + z_p, q.levitation)
    assert d[1] * q.primary_mass_kg == pytest.approx(lift - q.static_load_N, rel=1e-12)
    # a replaced variant flows through the parameter vector
    q2 = dataclasses.replace(q, secondary_stiffness_N_per_m=1e5)
    d2 = stepping.quarter_derivative(np.array([0.0, 0.0, 1e-3, 0.0, 0.0]), 0.0, V0, 0.0, 0.0,
                                    physics.quarter_param_vector(q2, IDEAL), track.flat())
    assert d2[3] == pytest.approx(-1e5 * 1e-3 / q.secondary_mass_kg)
