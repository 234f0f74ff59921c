"""Track profiles (track.py): analytic shapes, random roughness spectra, space-to-time mapping."""

import gymnasium as gym
import numpy as np
import pytest
from scipy.signal import welch
from scipy.special import sici

from hyperloop_env import POD_ID
from hyperloop_env.model import physics, stepping
from hyperloop_env.model import track
from hyperloop_env.envs.core import SuspensionCore
from hyperloop_env.model.params import VehicleParams

V0 = 150.0
FS = 600.0  # Hz: V0 / dx for the default 0.25 m grid
OCTAVES = [(0.5 * 2**k, min(2.0 ** (k + 1) * 0.5, 30.0)) for k in range(6)]  # 0.5-1, ..., 16-30 Hz


# ---------------------------------------------------------------------------
# Analytic features


def test_bump_shape():
    A, ell, x0 = 5e-3, 15.0, 15.0
    b = track.bump()  # paper section 4: 5 mm; our length 15 m, start 15 m
    s = np.linspace(0.0, ell, 301)[1:-1]
    np.testing.assert_allclose(b.elevation(x0 + s), A * np.sin(np.pi * s / ell), rtol=1e-12, atol=1e-17)
    assert b.elevation(x0 + ell / 2) == pytest.approx(A, rel=1e-15)
    np.testing.assert_array_equal(b.elevation([-100.0, 0.0, x0, x0 + ell, 1e4]), 0.0)
    # 15 m at 150 m/s lasts 0.1 s
    assert ell / V0 == pytest.approx(0.1)


def test_step_shape():
    st = track.step(2e-3, 10.0)
    np.testing.assert_array_equal(st.elevation([-5.0, 9.999]), 0.0)
    np.testing.assert_array_equal(st.elevation([10.0, 10.001, 1e6]), 2e-3)


def test_sines_shape_and_speed_scaling():
    amps, freqs, phases = [2e-3, 1e-3], [0.05, 9.0], [0.0, 0.3]
    sn = track.sines(amps, freqs, speed_m_s=V0, phases_rad=phases)
    t = np.linspace(0.0, 3.0, 2001)
    expected = sum(a * np.sin(2 * np.pi * f * t + p) for a, f, p in zip(amps, freqs, phases))
    np.testing.assert_allclose(sn.elevation(V0 * t), expected, atol=1e-15)
    # the profile is stored by wavelength: at 2V the 9 Hz sine is seen at 18 Hz
    fast = sn.elevation(2 * V0 * t)
    expected_fast = sum(a * np.sin(2 * np.pi * 2 * f * t + p) for a, f, p in zip(amps, freqs, phases))
    np.testing.assert_allclose(fast, expected_fast, atol=1e-15)


def test_superposition_and_flat():
    combo = track.bump() + track.step(1e-3, 40.0) + track.sines([1e-4], [9.0])
    x = np.linspace(-10.0, 100.0, 777)
    parts = track.bump().elevation(x) + track.step(1e-3, 40.0).elevation(x) + track.sines([1e-4], [9.0]).elevation(x)
    np.testing.assert_allclose(combo.elevation(x), parts, atol=1e-16)
    np.testing.assert_array_equal(track.flat().elevation(x), 0.0)
    rough = track.roughness(np.random.default_rng(1), 200.0)
    with_bump = rough + track.bump()
    np.testing.assert_allclose(with_bump.elevation(x), rough.elevation(x) + track.bump().elevation(x), atol=1e-16)


def test_grid_interpolation_and_ends():
    prof = track.TrackProfile(np.array([0.0, 1.0, 3.0]), 10.0, 2.0, np.zeros((0, 4)))
    np.testing.assert_allclose(prof.elevation([9.0, 10.0, 11.0, 12.0, 13.0, 14.0, 20.0]),
                               [0.0, 0.0, 0.5, 1.0, 2.0, 3.0, 3.0])
    assert prof.elevation(np.zeros((2, 3))).shape == (2, 3)


# ---------------------------------------------------------------------------
# Space, not time: the pod's rear corner and the speed


def test_rear_corner_sees_front_profile_L_over_V_later():
    v = VehicleParams()
    L = v.spacing_m
    dt = 0.005
    speed = L / dt  # so that L/V is one control step
    rough = track.roughness(np.random.default_rng(3), 400.0, speed_m_s=speed) + track.bump(start_m=30.0)
    states = np.zeros((1, 12))
    states[0, 1] = speed
    p = physics.pod_param_vector(v)
    front, rear, pos = [], [], []
    for _ in range(120):
        states, sig = stepping.pod_step(states, speed, 0.0, np.zeros((1, 4)), p, rough, dt, 4)
        front.append(sig[0, physics.S_TRACK])
        rear.append(sig[0, physics.N_CSIG + physics.S_TRACK])
        pos.append(sig[0, 2 * physics.N_CSIG + 3])
    front, rear, pos = np.array(front), np.array(rear), np.array(pos)
    assert np.abs(front).max() > 1e-3
    # the rear reads at step k+1 what the front read at step k, up to the surge-speed variation
    # (the drag changes with the gap; X drifts by a fraction of a millimetre from V t)
    np.testing.assert_allclose(rear[1:], front[:-1], atol=1e-6)
    assert np.abs(rear[1:] - front[:-1]).max() < 1e-3 * np.abs(front).max()
    # at the wrong delay they would not agree
    assert np.abs(rear[2:] - front[:-2]).max() > 1e-4
    # and both are the profile at X +- L/2 (magnitude: the pod's S_TRACK sign is reported as a bug)
    np.testing.assert_allclose(np.abs(front), np.abs(rough.elevation(pos + L / 2)), atol=1e-12)
    np.testing.assert_allclose(np.abs(rear), np.abs(rough.elevation(pos - L / 2)), atol=1e-12)


# ---------------------------------------------------------------------------
# Random roughness: PSD (eq. 16/17, REFERENCE §3.2)


def _band_ratios(z, fs, G_of_f, bands, nperseg=2**15):
    f, P = welch(z, fs=fs, nperseg=nperseg)
    G = G_of_f(f[1:])
    f, P = f[1:], P[1:]
    return np.array([P[(f >= lo) & (f < hi)].sum() / G[(f >= lo) & (f < hi)].sum() for lo, hi in bands])


def _temporal_psd(form, speed, gen_speed=V0, A=1e-6):
    """G(f) = 2 pi Phi(2 pi f / V) / V: one-sided per-Hz PSD of the profile seen at speed V."""
    return lambda f: 2 * np.pi * track.roughness_psd(2 * np.pi * f / speed, A, gen_speed, form) / speed


@pytest.fixture(scope="module")
def rough_profiles():
    # 200 km: the 0.5-1 Hz octave then holds ~700 spatial modes, so a +-20 % band check is > 4 sigma
    return {form: track.roughness(np.random.default_rng(2024), 200_000.0, form=form, taper_m=0.0)
            for form in ("eq17", "eq16")}


@pytest.mark.parametrize("form", ["eq17", "eq16"])
def test_roughness_psd_matches_analytic(form, rough_profiles):
    prof = rough_profiles[form]
    t = np.arange(0.0, 200_000.0 / V0, 1.0 / FS)
    z = prof.elevation(V0 * t)
    ratios = _band_ratios(z, FS, _temporal_psd(form, V0), OCTAVES)
    assert np.all(np.abs(ratios - 1.0) < 0.2), ratios


def test_analytic_temporal_forms():
    f = np.array([0.5, 1.0, 3.0, 10.0])
    A = 1e-6
    # eq17: G = A V / (2 pi f^2) per Hz;  eq16: G = A V / f
    np.testing.assert_allclose(_temporal_psd("eq17", V0)(f), A * V0 / (2 * np.pi * f**2), rtol=1e-12)
    np.testing.assert_allclose(_temporal_psd("eq16", V0)(f), A * V0 / f, rtol=1e-12)
    with pytest.raises(ValueError, match="form"):
        track.roughness_psd(1.0, form="iso8608")


def test_speed_shifts_frequency_content(rough_profiles):
    """The same spatial profile at 2V: every spatial band is seen at twice the frequency."""
    prof = rough_profiles["eq17"]
    t = np.arange(0.0, 200_000.0 / (2 * V0), 1.0 / FS)
    z_fast = prof.elevation(2 * V0 * t)
    bands_fast = [(1.0 * 2**k, 2.0 ** (k + 1)) for k in range(5)]  # 1-2, ..., 16-32 Hz
    # the eq.17 spatial PSD does not depend on speed: the 2V temporal PSD is the analytic one at 2V
    ratios = _band_ratios(z_fast, FS, _temporal_psd("eq17", 2 * V0), bands_fast)
    assert np.all(np.abs(ratios - 1.0) < 0.2), ratios
    # band [f1, f2] at V carries the power of band [2 f1, 2 f2] at 2V
    t_slow = np.arange(0.0, 200_000.0 / V0, 1.0 / FS)
    z_slow = prof.elevation(V0 * t_slow)
    f_s, P_s = welch(z_slow, fs=FS, nperseg=2**15)
    f_f, P_f = welch(z_fast, fs=FS, nperseg=2**15)
    for lo, hi in [(0.5, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 8.0)]:
        slow = np.trapezoid(P_s[(f_s >= lo) & (f_s <= hi)], f_s[(f_s >= lo) & (f_s <= hi)])
        fast = np.trapezoid(P_f[(f_f >= 2 * lo) & (f_f <= 2 * hi)], f_f[(f_f >= 2 * lo) & (f_f <= 2 * hi)])
        assert fast == pytest.approx(slow, rel=0.1)
    # no content below the longest wavelength's frequency (300 m: 0.5 Hz at V, 1 Hz at 2V)
    assert P_f[(f_f > 0.05) & (f_f < 0.5)].max() < 1e-3 * P_f[(f_f > 1.2) & (f_f < 1.5)].min()


def test_roughness_is_seeded_and_tapered():
    a = track.roughness(np.random.default_rng(7), 500.0)
    b = track.roughness(np.random.default_rng(7), 500.0)
    c = track.roughness(np.random.default_rng(8), 500.0)
    np.testing.assert_array_equal(a.grid, b.grid)
    assert not np.array_equal(a.grid, c.grid)
    x = a.x0_m + a.dx_m * np.arange(a.grid.size)
    np.testing.assert_array_equal(a.grid[x < 0.0], 0.0)
    # fade-in over the first 20 m: starts at zero, no jump for a pod starting at x = 0
    assert a.elevation(0.0) == 0.0
    assert abs(a.elevation(0.25)) < 1e-3 * np.abs(a.grid).max()
    assert track.roughness(np.random.default_rng(7), 500.0, roughness_A_m=0.0).grid.max() == 0.0


# ---------------------------------------------------------------------------
# Random roughness on the env's own tracks: 5 s at 150 m/s (855 m), not a 200 km profile


def _octave_variance(lo_hz, hi_hz, form, A=1e-6, V=V0):
    """∫ G(f) df over [lo, hi] Hz of the specified PSD (closed forms of _temporal_psd)."""
    if form == "eq17":
        return A * V / (2 * np.pi) * (1.0 / lo_hz - 1.0 / hi_hz)
    return A * V * np.log(hi_hz / lo_hz)


def _spec_autocovariance(lag_s, form, A=1e-6, V=V0, f1=V0 / 300.0, f2=V0 / 1.0):
    """r(τ) = ∫ G(f) cos(2π f τ) df over the generated band (1-300 m waves: 0.5-150 Hz), in closed form."""
    a = 2 * np.pi * np.asarray(lag_s, dtype=float)
    r = np.full(a.shape, _octave_variance(f1, f2, form, A, V))
    b = a[a > 0]
    if form == "eq17":  # ∫ cos(bf)/f² df = -cos(bf)/f - b Si(bf)
        prim = lambda f: -np.cos(b * f) / f - b * sici(b * f)[0]  # noqa: E731
        r[a > 0] = A * V / (2 * np.pi) * (prim(f2) - prim(f1))
    else:  # ∫ cos(bf)/f df = Ci(bf)
        r[a > 0] = A * V * (sici(b * f2)[1] - sici(b * f1)[1])
    return r


ENV_SEEDS = 2000  # per-seed octave power scatters by ~90 % in 0.5-1 Hz (3 lines, 2 bins): 2 % on the mean


@pytest.mark.parametrize("form", ["eq17", "eq16"])
def test_env_roughness_octave_variances(form):
    """What the env draws: octave variances within ±10 % of the specified PSD from 0.5 to 30 Hz, total ±5 %.

    The tracks are the env's own (``SuspensionCore.make_track``, as ``reset`` calls it, checked against
    ``gym.make(...).reset(seed=...)`` below), sampled along the pod's path at 150 m/s every 0.25 m
    (600 Hz) from x = 20 m (the end of the fade-in) to 750 m (t = 5 s): 4.87 s, 0.205 Hz bins.
    A record that short smears an octave over its neighbours, so the octave powers of the
    Hann-windowed periodogram are compared with what the same estimator gives for a process with
    exactly the specified PSD: ``E|X_m|² = Σ_τ r(τ) ρ_w(τ) e^{-2πi mτ/N}``, with r the PSD's
    autocovariance (closed form) and ρ_w the window's autocorrelation. The total is the mean square
    over the record against ∫ G df (an unwindowed, unbiased estimate for a stationary zero-mean track).
    Before the exact-variance lines the 0.5-1 Hz octave read 1.15 (eq17) and the total 1.12.
    """
    core = SuspensionCore(2, 1, roughness_form=form)  # the default pod: 150 m/s, 5 s episodes
    assert core.speed0 == V0 and core.episode_s == 5.0
    env = gym.make(POD_ID, roughness_form=form)
    env.reset(seed=11)
    env_track = env.unwrapped.track
    env.close()
    np.testing.assert_array_equal(env_track.grid, core.make_track("roughness", np.random.default_rng(11)).grid)
    assert env_track.dx_m * FS == V0  # the grid, seen at 150 m/s, is sampled at 600 Hz

    x = np.arange(20.0, V0 * core.episode_s, env_track.dx_m)
    n = x.size
    w = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(n) / n)  # Hann
    f = np.fft.rfftfreq(n, 1.0 / FS)
    bands = OCTAVES  # 0.5-1, 1-2, ..., 16-30 Hz

    power = np.zeros(f.size)
    mean_square = 0.0
    for s in range(ENV_SEEDS):
        z = core.make_track("roughness", np.random.default_rng(s)).elevation(x)
        power += np.abs(np.fft.rfft(w * z)) ** 2
        mean_square += np.mean(z * z)
    power /= ENV_SEEDS
    mean_square /= ENV_SEEDS

    # the same estimator's expectation for the specified PSD
    lags = np.arange(n)
    g = _spec_autocovariance(lags / FS, form) * np.correlate(w, w, "full")[n - 1:]
    m = np.nonzero(f < bands[-1][1] + 1.0)[0]
    expected = g[0] + 2.0 * (g[None, 1:] * np.cos(2 * np.pi * np.outer(m, lags[1:]) / n)).sum(axis=1)

    ratios = np.array([power[m][(f[m] >= lo) & (f[m] < hi)].sum() / expected[(f[m] >= lo) & (f[m] < hi)].sum()
                       for lo, hi in bands])
    total = mean_square / _octave_variance(V0 / 300.0, V0 / 1.0, form)
    assert np.all(np.abs(ratios - 1.0) < 0.10), ratios
    assert abs(total - 1.0) < 0.05, total


@pytest.mark.parametrize("form", ["eq17", "eq16"])
def test_roughness_line_variances_are_exact(form):
    """The generator's own spectrum, exactly: each line carries the PSD's integral over its frequency cell.

    On the env's default track the lines' variances add up to the band's variance (to rounding) and,
    octave by octave, to the analytic octave integral within ±5 % (a line next to an octave edge
    carries a bit of the neighbour's cell: at most half a line of ~7 per octave). The midpoint
    rule ``Φ(Ω_k) ΔΩ`` on the track's own 855.5 m period gave 1.22 in 0.5-1 Hz and 1.13 in total.
    """
    core = SuspensionCore(2, 1, roughness_form=form)
    args = (float(core.track_length_m), core.roughness_A_m, core.speed0, form, 0.25, 1.0, 300.0, 20.0, -5.0)
    core.make_track("roughness", np.random.default_rng(0))
    hits = track._roughness_plan.cache_info().hits
    plan = track._roughness_plan(*args)
    assert track._roughness_plan.cache_info().hits == hits + 1  # args as the env's call: its cached plan
    f_line = plan.line_omega * V0 / (2 * np.pi)
    assert f_line.min() >= 0.5 and f_line.max() <= 150.0 * (1 + 1e-12)
    np.testing.assert_allclose(plan.line_var, (plan.coef_scale / (plan.n_fft / 2.0)) ** 2, rtol=1e-14)
    # variance in space = variance in time: ∫ G df over 0.5-150 Hz
    assert plan.line_var.sum() == pytest.approx(_octave_variance(0.5, 150.0, form), rel=1e-12)
    for lo, hi in OCTAVES:
        inside = plan.line_var[(f_line >= lo) & (f_line < hi)].sum()
        assert inside / _octave_variance(lo, hi, form) == pytest.approx(1.0, abs=0.05), (lo, hi)


# ---------------------------------------------------------------------------
# White noise (paper section 4: 1 mm peak)


def test_white_noise_peak_and_band():
    wn = track.white_noise(np.random.default_rng(5), 3000.0, peak_m=1e-3, bandwidth_hz=50.0)
    assert np.abs(wn.grid).max() == pytest.approx(1e-3, rel=1e-14)
    x = wn.x0_m + wn.dx_m * np.arange(wn.grid.size)
    np.testing.assert_array_equal(wn.grid[x < 0.0], 0.0)
    z = wn.elevation(V0 * np.arange(0.0, 3000.0 / V0, 1.0 / FS))
    f, P = welch(z, fs=FS, nperseg=2048)
    inside = P[(f > 2.0) & (f < 45.0)]
    outside = P[(f > 60.0) & (f < 250.0)]
    assert outside.max() < 1e-3 * inside.mean()  # band-limited to 50 Hz at 150 m/s
    assert inside.max() / inside.min() < 20.0  # and roughly flat inside (a periodogram scatters)
    assert track.white_noise(np.random.default_rng(5), 100.0, peak_m=2.5e-3).grid.__abs__().max() == pytest.approx(2.5e-3)


# ---------------------------------------------------------------------------
# Bad inputs


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: track.bump(length_m=0.0), "length_m"),
        (lambda: track.bump(length_m=-3.0), "length_m"),
        (lambda: track.sines([1e-3], [0.0]), "frequencies"),
        (lambda: track.sines([1e-3, 2e-3], [1.0]), "same length"),
        (lambda: track.roughness(np.random.default_rng(0), -10.0), "length_m"),
        (lambda: track.roughness(np.random.default_rng(0), 100.0, dx_m=0.0), "dx_m"),
        (lambda: track.roughness(np.random.default_rng(0), 100.0, min_wavelength_m=0.3), "min_wavelength_m"),
        (lambda: track.roughness(np.random.default_rng(0), 100.0, roughness_A_m=-1e-6), "roughness_A_m"),
        (lambda: track.roughness(np.random.default_rng(0), 100.0, form="eq18"), "form"),
        (lambda: track.white_noise(np.random.default_rng(0), 100.0, bandwidth_hz=0.0), "bandwidth_hz"),
        (lambda: track.white_noise(np.random.default_rng(0), 100.0, peak_m=-1e-3), "peak_m"),
        (lambda: track.white_noise(np.random.default_rng(0), 100.0, bandwidth_hz=500.0), "Nyquist"),
        (lambda: track.TrackProfile(np.array([0.0]), 0.0, 1.0, np.zeros((0, 4))), "grid"),
        (lambda: track.TrackProfile(np.array([0.0, np.nan]), 0.0, 1.0, np.zeros((0, 4))), "finite"),
        (lambda: track.TrackProfile(np.zeros(3), 0.0, 0.0, np.zeros((0, 4))), "dx_m"),
        (lambda: track.TrackProfile(np.zeros(3), 0.0, 1.0, np.ones((5, 4))), "at most"),
        (lambda: track.TrackProfile(np.zeros(3), 0.0, 1.0, [[track.FEATURE_SINE, 1e-3, 0.0, 0.0]]), "wavelength"),
        (lambda: track.roughness(np.random.default_rng(0), 100.0)
         + track.roughness(np.random.default_rng(0), 200.0), "different grids"),
    ],
)
def test_bad_inputs_raise(make, match):
    with pytest.raises(ValueError, match=match):
        make()
