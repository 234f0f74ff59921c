"""Stepped sine on the nonlinear pod against python-control's linear closed loop (hyperloop_env.analysis)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import hyperloop_env
from hyperloop_env.analysis import linear, sweep
from hyperloop_env.analysis.policies import controller_policy, linear_realisation
from hyperloop_env.model.compensators import rk4_map
from hyperloop_env.model.linear import quarter_state_space

POD = hyperloop_env.POD_ID
# 0.5-30 Hz: away from the lowest frequencies (the slowest filter modes need longer to settle) and from the
# control Nyquist; 2 s windows keep the test short
PLAN = sweep.plan_sweep(0.5, 30.0, 7, amplitude_m=1e-4, window_s=2.0, settle_s=2.0)
CHECKED = ("body_acc_heave", "body_acc_front", "travel_front", "travel_rear", "air_gap_front", "actuator_force_front")


def _loop(ap):
    import gymnasium as gym

    env = gym.make(POD, **ap.env_kwargs)
    core = env.unwrapped.core
    env.close()
    return linear.pod_loop(linear_realisation(ap.policy), core.vehicle, core.actuators, core.control_dt_s,
                           core.substeps, core.observe, core.speed0)


@pytest.fixture(scope="module", params=[("passive", {}), ("lqg", {"actuators": "ideal"})], ids=["passive", "lqg"])
def swept(request):
    name, kw = request.param
    # lqg untuned (tuned=False): the tuned options would be tuned first for the ideal actuators (minutes)
    ap = controller_policy(name, POD, kw, **({"tuned": False} if name == "lqg" else {}))
    res = sweep.run_sweep(ap.policy, POD, ap.env_kwargs, PLAN)
    return name, ap, res, linear.linear_response(_loop(ap), res.frequencies_hz, "track")


def test_stepped_sine_matches_python_control_within_half_a_db(swept):
    name, _, res, H = swept
    assert not res.terminated.any()
    for o in CHECKED:
        j = res.outputs.index(o)
        if name == "passive" and o.startswith("actuator"):
            assert np.all(np.abs(res.response[:, j]) < 1e-6) and np.all(np.abs(H[:, j]) == 0)
            continue
        db = 20 * np.log10(np.abs(res.response[:, j]) / np.abs(H[:, j]))
        assert np.all(np.abs(db) < 0.5), (name, o, db)
        dphi = np.degrees(np.angle(res.response[:, j] / H[:, j]))
        assert np.all(np.abs(dphi) < 3.0), (name, o, dphi)


def test_linear_loop_at_small_amplitude_has_small_distortion(swept):
    _, _, res, _ = swept
    j = res.outputs.index("body_acc_heave")
    assert np.nanmax(res.thd[:, j]) < 0.02, res.thd[:, j]
    assert np.all(res.harmonics_used[res.frequencies_hz < 20] == sweep.N_HARMONICS)


def test_distortion_grows_with_amplitude_for_the_nonlinear_lift():
    # the lift's exponential: 10 mm at 1 Hz distorts far more than 0.1 mm (and the fit says so)
    ap = controller_policy("passive", POD, {})
    lo = sweep.run_sweep(ap.policy, POD, ap.env_kwargs, sweep.plan_sweep(8.0, 9.0, 2, 1e-4, window_s=1.0,
                                                                          settle_s=1.0))
    hi = sweep.run_sweep(ap.policy, POD, ap.env_kwargs, sweep.plan_sweep(8.0, 9.0, 2, 3e-3, window_s=1.0,
                                                                          settle_s=1.0))
    j = lo.outputs.index("air_gap_front")
    assert np.all(hi.thd[:, j] > 10 * lo.thd[:, j])


def test_passive_heave_in_phase_is_the_quarter_suspension():
    # with L = 2 sqrt(I/m) the corners decouple: the pod's heave, both corners in phase, is Table 2's corner
    # (eq. 10): |s^2 G_s(s)| up to the sampling (the step-mean accelerometer, RK4), < 0.15 dB below 10 Hz
    ap = controller_policy("passive", POD, {"actuators": "ideal"})
    loop = _loop(ap)
    f = np.array([0.5, 1.0, 2.0, 3.1, 5.0, 10.0])
    H = linear.linear_response(loop, f, "heave")[:, linear.LINEAR_OUTPUTS.index("body_acc_heave")]
    import gymnasium as gym

    env = gym.make(POD)
    q = env.unwrapped.core.vehicle.corner_params
    env.close()
    quarter = quarter_state_space(q)
    G = np.array([quarter(2j * np.pi * x)[2, 0] for x in f])  # a_s / z_t
    assert np.all(np.abs(20 * np.log10(np.abs(H) / np.abs(G))) < 0.15)


def test_rk4_track_map_at_zero_frequency_is_the_held_input_map():
    q = quarter_state_space()
    A, B = np.asarray(q.A), np.asarray(q.B)[:, :1]
    _, Bd = rk4_map(A, B, 0.005, 4)
    Gt = linear.rk4_track_map(A, B, 0.005, 4, [0.0])[0]
    np.testing.assert_allclose(Gt.real, Bd, rtol=1e-12, atol=1e-15)
    assert np.all(Gt.imag == 0)


def test_fit_harmonics_recovers_known_phasors_under_drift():
    theta = np.linspace(0, 2 * np.pi * 7, 700, endpoint=False)
    y = 0.3 + 0.01 * np.linspace(-1, 1, 700) + 2.0 * np.cos(theta - 0.4) + 0.1 * np.sin(3 * theta)
    Y = sweep.fit_harmonics(y[:, None], theta)[:, 0]
    assert abs(Y[0] - 2.0 * np.exp(-0.4j)) < 1e-10
    assert abs(Y[2] - (-0.1j)) < 1e-10
    assert abs(Y[1]) < 1e-10 and abs(Y[3]) < 1e-10


def test_margins_passive_infinite_and_lead_gain_interval_by_eigenvalues():
    m = linear.loop_margins(_loop(controller_policy("passive", POD, {})))
    assert m["stable"] and math.isinf(m["gain_margin_up_db"]) and math.isinf(m["disk_margin"])
    loop = _loop(controller_policy("lead", POD, {}))
    m = linear.loop_margins(loop)
    assert m["stable"]
    up = m["gain_margin_up_db"]
    assert 0 < up < 20
    # just inside the interval the loop is stable, just outside it is not (independent of the bisection)
    assert linear.spectral_radius(loop, 0, 10 ** ((up - 0.05) / 20)) < 1.0
    assert linear.spectral_radius(loop, 0, 10 ** ((up + 0.05) / 20)) >= 1.0
    # here the destabilising crossing is the classical one, and the disk margin is more conservative
    assert abs(m["classical_gain_margin_db"] - up) < 0.05
    assert m["disk_gain_margin_db"] <= up + 0.05


def test_plan_refuses_impossible_sweeps():
    with pytest.raises(ValueError, match="Nyquist"):
        sweep.plan_sweep(0.1, 150.0, 10)
    with pytest.raises(ValueError, match="period"):
        sweep.plan_sweep(0.1, 10.0, 10, window_s=5.0)
    p = sweep.plan_sweep(0.1, 50.0, 30)
    np.testing.assert_allclose(p.frequencies_hz * p.window_steps * p.control_dt_s, p.cycles, rtol=1e-12)
    assert np.all(np.abs(p.frequencies_hz / np.geomspace(0.1, 50, 30) - 1) < 0.02)


def test_an_unstable_linear_loop_has_no_margins():
    # lead_pd's PD as an active damper behind the physical damper's 10 Hz lag is unstable as a linear loop (the
    # env's dissipative damper is what keeps it stable); with ideal actuators it is stable
    m = linear.loop_margins(_loop(controller_policy("lead_pd", POD, {})))
    assert not m["stable"] and math.isnan(m["gain_margin_up_db"]) and math.isnan(m["disk_margin"])
    assert linear.loop_margins(_loop(controller_policy("lead_pd", POD, {"actuators": "ideal"})))["stable"]
