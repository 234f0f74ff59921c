"""Closed-loop acceleration PSDs: the analytic prediction against the simulated env, and the
ordering of the baselines on roughness through the shared evaluator.

Analytic PSD of the body acceleration the env reports
-----------------------------------------------------
The env's body acceleration is the mean over each 5 ms control step, ``(ż_s(t+T) − ż_s(t))/T``
(``hyperloop_env.model.physics``), not the acceleration at the sample. Its transfer function from the
track therefore carries the boxcar average ``e^{−jωT/2} sinc(fT)``:

* passive (a continuous LTI plant, no controller): ``|s² G_s(j2πf)|² sinc²(fT)`` times the track
  PSD, computed here from ``physics.quarter_state_space`` alone (independent of reproduce.py);
* lead + PD (a discrete controller in the loop, zero-order hold): the sampled closed loop of
  ``baselines.design.sampled_plant`` evaluated at ``z = e^{jωT}`` with the track treated exactly
  over each step, times ``(1 − z⁻¹)/T`` for the step mean
  (``hyperloop_env.reproduce.closed_loop_track_response``). For the passive loop that function
  equals the continuous form above to round-off, which the first test checks.

The simulations run the linear QuarterSuspension env (ideal actuators, exact state observations)
on ``roughness``, 16 seeds of 20 s side by side in the native vector env (the cost is per step,
not per seed), and the Welch PSD is compared band by band (octaves over
1–30 Hz, band-integrated powers) with the analytic PSD of the track model the env draws from.

The ideal actuators get ranges wide enough never to bind (1 MN): with the env's default ideal
ranges (±50 kN actuator, ±20 kN damper command) the PD of lead + PD, which acts on the absolute
body displacement and so fights the long (0.5 Hz) track waves, asks for up to ~90 kN and sits at
the ±20 kN clip in about 40 % of the steps on this roughness; the loop is then no longer linear and
its 1–8 Hz acceleration power is 4–7 times the linear prediction (the reproduction report gives
the saturated fraction). The analytic PSD is that of the linear loop, so the test keeps it linear
and checks that it stays so.
"""

import gymnasium as gym
import numpy as np
import pytest

import hyperloop_env
from baselines import make_controller
from hyperloop_env import reproduce
from hyperloop_env.model import physics
from hyperloop_env.metrics import spectra
from hyperloop_env.metrics.evaluation import evaluate, rollout
from hyperloop_env.model.params import ActuatorParams

DT = 0.005
EPISODE_S = 20.0
SKIP_S = 2.0  # the roughness fades in over the first 20 m; let the loop settle
SEEDS = list(range(11, 27))  # 16 episodes side by side: 288 s of record, 4 s Welch segments
OCTAVES = [(1.0, 2.0), (2.0, 4.0), (4.0, 8.0), (8.0, 16.0), (16.0, 30.0)]
UNLIMITED = ActuatorParams(mode="ideal", ideal_force_limit_N=1e6, damper_force_range_N=1e6)
ENV_KW = dict(linear=True, actuators=UNLIMITED, observe="state", sensor_noise=0, episode_s=EPISODE_S,
              max_episode_steps=int(round(EPISODE_S / DT)))


@pytest.fixture(scope="module")
def env():
    e = gym.make(hyperloop_env.QUARTER_ID, **ENV_KW)
    yield e
    e.close()


def _continuous_passive_psd(f, q):
    """|s² G_s|² sinc²(fT) G_t: the passive body acceleration averaged over each control step."""
    h = np.asarray(physics.quarter_state_space(q)[2, 0](2j * np.pi * f)).ravel()  # z_t -> z̈_s
    return np.abs(h) ** 2 * np.sinc(f * DT) ** 2 * spectra.track_displacement_psd_hz(f, 1e-6, 150.0)


def test_sampled_response_is_exact_for_the_passive_loop(env):
    f = np.linspace(0.05, 99.0, 2000)
    q = env.unwrapped.core.quarter
    h = reproduce.closed_loop_track_response(make_controller("passive", env), f)
    analytic = _continuous_passive_psd(f, q) / spectra.track_displacement_psd_hz(f, 1e-6, 150.0)
    np.testing.assert_allclose(np.abs(h) ** 2, analytic, rtol=1e-8)


@pytest.mark.parametrize("name", ["passive", "lead_pd"])
def test_analytic_psd_matches_simulation(env, name):
    ctrl = make_controller(name, env)
    recs = rollout(ctrl, hyperloop_env.QUARTER_ID, ENV_KW, "roughness", SEEDS, name=name)
    assert all(r.termination == "time_limit" and r.length == ENV_KW["max_episode_steps"] for r in recs)
    for r in recs:  # the loop stayed linear: no force near the (wide) clip
        assert np.abs(r.signals["actuator_force_N"]).max() < 0.5 * UNLIMITED.force_limit_N
        assert np.abs(r.signals["damper_force_N"]).max() < 0.5 * UNLIMITED.damper_force_range_N
    skip = int(round(SKIP_S / DT))
    acc = np.stack([r.signals["body_acc_m_s2"][skip:, 0] for r in recs])
    est = spectra.welch_psd(acc, 1.0 / DT)
    f = est.frequencies_hz
    welch = est.psd.mean(axis=0)
    fp = f[f > 0]
    if name == "passive":
        analytic = _continuous_passive_psd(fp, env.unwrapped.core.quarter)
    else:
        h = reproduce.closed_loop_track_response(ctrl, fp)
        analytic = np.abs(h) ** 2 * spectra.track_displacement_psd_hz(fp, 1e-6, 150.0)
    welch = welch[f > 0]
    for lo, hi in OCTAVES:
        k = (fp >= lo) & (fp < hi)
        ratio = welch[k].sum() / analytic[k].sum()  # band powers (same bins, same spacing)
        print(f"{name} {lo:g}-{hi:g} Hz: simulated/analytic band power {ratio:.3f}")
        assert 0.8 <= ratio <= 1.2, f"{name}: {lo:g}-{hi:g} Hz, simulated/analytic band power {ratio:.3f}"


# ---------------------------------------------------------------------------
# Ordering of the baselines on roughness (Wk-weighted r.m.s. body acceleration, shared evaluator)
#
# HyperloopPod-v1, 8 seeds of 5 s. Measured (mean Wk r.m.s. [m/s²], seeds 1e6 … 1e6+7; the ratios
# asserted below held for three disjoint sets of 8 seeds, with the margins noted):
#
# * Default pod (physical actuators, sensors with noise): skyhook 1.46 ≈ lead_pd 1.51 < lead 1.89
#   < passive 2.19 (lead/passive 0.81–0.86, lead_pd/lead 0.78–0.88). With sensors the lead measures
#   the air gap z_p − z_t (the absolute z_p is not observable), which stiffens the magnet-track
#   coupling and beats passive. Skyhook and lead_pd are within a few per cent of each other (either
#   order), so their order is not asserted. The baselines' remark that lead_pd is worse than passive
#   in physical mode holds only with state observations, and there as a tie within the seed spread
#   (16 x 5 s: 2.20 vs 2.18), so it is not asserted either.
# * Ideal actuators, state observations (the paper's setting): lqr 0.70 < skyhook 1.15 < lead_pd 1.65
#   < passive 2.19 < lead 3.28 (ratios ≤ 0.63, 0.76, 0.82, 0.77). The paper's lead feeds back the
#   absolute z_p through an actuator whose reaction acts on the body; the loop keeps a lightly damped
#   2.4 Hz body mode (ζ ≈ 0.05), so it is worse than passive (and can reach the 40 mm travel limit).
#   The PD on z_s more than makes up for it, although its damper command sits at the ±20 kN clip of
#   the env's ideal mode for much of the time (see the module docstring).

POD_SEEDS = [1_000_000 + i for i in range(8)]
POD_EPISODE_S = 5.0


def _wk(names, **kw):
    kw = dict(kw, episode_s=POD_EPISODE_S, max_episode_steps=int(round(POD_EPISODE_S / DT)))
    env = gym.make(hyperloop_env.POD_ID, **kw)
    try:
        out = {}
        for name in names:
            metrics, _ = evaluate(make_controller(name, env), hyperloop_env.POD_ID, kw, ["roughness"], POD_SEEDS,
                                  name=name)
            assert all(m.episode_length_s == pytest.approx(POD_EPISODE_S) or m.termination != "time_limit"
                       for m in metrics)
            out[name] = float(np.mean([m.wk_rms_m_s2 for m in metrics]))
        return out
    finally:
        env.close()


def test_ordering_default_physical_pod():
    wk = _wk(["passive", "lead", "lead_pd", "skyhook"])
    assert wk["lead_pd"] < 0.95 * wk["lead"], wk
    assert wk["lead"] < 0.92 * wk["passive"], wk
    assert wk["skyhook"] < 0.9 * wk["passive"], wk


def test_ordering_ideal_state_pod():
    wk = _wk(["passive", "lead", "lead_pd", "skyhook", "lqr"], actuators="ideal", observe="state")
    assert wk["lqr"] < 0.8 * wk["skyhook"], wk
    assert wk["skyhook"] < 0.85 * wk["lead_pd"], wk
    assert wk["lead_pd"] < 0.9 * wk["passive"], wk
    assert wk["passive"] < 0.85 * wk["lead"], wk
