"""Tests for hyperloop_env.metrics.spectra: Welch PSD, UTACV assessment, track and model PSDs."""

import math

import control
import numpy as np
import pytest

from hyperloop_env.metrics import spectra
from hyperloop_env.model import track
from hyperloop_env.metrics.criteria import STANDARD_GRAVITY_M_S2, utacv_curve
from hyperloop_env.metrics.spectra import UNITS_G2, UNITS_SI, Psd


# --- Welch ---------------------------------------------------------------------


def test_welch_sinusoid_power_is_half_amplitude_squared():
    fs, f0, a = 200.0, 5.0, 0.3
    t = np.arange(int(60 * fs)) / fs
    psd = spectra.welch_psd(a * np.sin(2 * np.pi * f0 * t + 0.4), fs)
    assert psd.units == UNITS_SI and psd.resolution_hz == pytest.approx(0.25)
    peak = np.abs(psd.frequencies_hz - f0) <= 4 * psd.resolution_hz
    power = psd.psd[peak].sum() * psd.resolution_hz
    assert power == pytest.approx(a**2 / 2, rel=0.01)


def test_welch_white_noise_level():
    fs, sigma = 200.0, 0.5
    x = np.random.default_rng(0).normal(0.0, sigma, int(200 * fs))
    psd = spectra.welch_psd(x, fs)
    interior = psd.psd[1:-1]  # DC and Nyquist bins carry half the weight
    expected = 2 * sigma**2 / fs
    assert np.mean(interior) == pytest.approx(expected, rel=0.10)
    assert np.median(interior) == pytest.approx(expected, rel=0.10)
    assert psd.rms() == pytest.approx(sigma, rel=0.05)


def test_welch_segment_clipped_to_signal_and_batched():
    fs = 200.0
    x = np.random.default_rng(1).normal(size=(3, int(2 * fs)))  # 2 s, shorter than 4 s
    psd = spectra.welch_psd(x, fs)
    assert psd.resolution_hz == pytest.approx(0.5)
    assert psd.psd.shape == (3, psd.frequencies_hz.size)
    psd_t = spectra.welch_psd(x.T, fs, axis=0)
    np.testing.assert_allclose(psd_t.psd, psd.psd)


def test_to_g2_per_hz():
    psd = Psd(np.array([0.0, 1.0]), np.array([1.0, 2.0]), UNITS_SI)
    g2 = spectra.to_g2_per_hz(psd)
    assert g2.units == UNITS_G2
    np.testing.assert_allclose(g2.psd, np.array([1.0, 2.0]) / STANDARD_GRAVITY_M_S2**2)
    np.testing.assert_allclose(spectra.to_g2_per_hz(np.array([9.80665**2])), [1.0])
    with pytest.raises(ValueError, match="expected"):
        spectra.to_g2_per_hz(g2)


# --- UTACV assessment -----------------------------------------------------------


def _grid():
    return np.arange(0.0, 100.0 + 1e-9, 0.25)


def test_utacv_half_the_curve():
    curve = utacv_curve()
    f = _grid()
    level = np.zeros_like(f)
    inside = (f >= 0.1) & (f <= 100)
    level[inside] = 0.5 * curve.limit(f[inside])
    result = spectra.utacv_assessment(Psd(f, level, UNITS_G2), curve, band=(0.5, 20.0))
    assert result.worst_ratio == pytest.approx(0.5, rel=1e-12)
    assert result.met_up_to_hz == 20.0
    assert result.met and result.band_hz == (0.5, 20.0)


def test_utacv_partially_met_and_failing_at_start():
    curve = utacv_curve()
    f = _grid()[2:]  # from 0.5 Hz, inside the curve's range
    factor = np.where(f < 4.0, 0.5, 2.0)
    factor[f > 12.0] = 3.0
    result = spectra.utacv_assessment(Psd(f, factor * curve.limit(f), UNITS_G2), curve)
    assert result.met_up_to_hz == pytest.approx(3.75)
    assert result.worst_ratio == pytest.approx(3.0)
    assert result.worst_frequency_hz == pytest.approx(12.25)
    assert not result.met
    failing = spectra.utacv_assessment(Psd(f, 2 * curve.limit(f), UNITS_G2), curve)
    assert math.isnan(failing.met_up_to_hz)


def test_utacv_assessment_rejects_si_units_and_empty_band():
    f = np.linspace(0.5, 20, 10)
    with pytest.raises(ValueError, match="to_g2_per_hz"):
        spectra.utacv_assessment(Psd(f, np.ones_like(f), UNITS_SI))
    with pytest.raises(ValueError, match="no PSD bin"):
        spectra.utacv_assessment(Psd(f, np.ones_like(f), UNITS_G2), band=(30.0, 40.0))


# --- track and model PSDs ---------------------------------------------------------


def test_track_displacement_psd_forms():
    f = np.array([0.5, 2.0, 10.0])
    a, v = 1e-6, 150.0
    np.testing.assert_allclose(spectra.track_displacement_psd_hz(f, a, v), a * v / (2 * np.pi * f**2))
    # eq. 16 read literally: S(ω) = A V/ω per rad/s, so G(f) = 2π S(2πf) = A V / f
    np.testing.assert_allclose(spectra.track_displacement_psd_hz(f, a, v, form="eq16"), a * v / f)
    with pytest.raises(ValueError, match="> 0 Hz"):
        spectra.track_displacement_psd_hz([0.0, 1.0])


def test_track_generator_matches_its_temporal_psd():
    # A profile from hyperloop_env.model.track, sampled at speed V, has the per-Hz PSD
    # of track_displacement_psd_hz inside the generated band (0.5-150 Hz at 150 m/s).
    v, fs, duration = 150.0, 400.0, 60.0
    profile = track.roughness(np.random.default_rng(3), v * duration + 50.0, speed_m_s=v, taper_m=0.0)
    z = profile.elevation(v * np.arange(int(duration * fs)) / fs)
    psd = spectra.welch_psd(z, fs, units="m^2/Hz")
    band = (psd.frequencies_hz >= 2.0) & (psd.frequencies_hz <= 20.0)
    ratio = psd.psd[band] / spectra.track_displacement_psd_hz(psd.frequencies_hz[band], 1e-6, v)
    assert np.mean(ratio) == pytest.approx(1.0, rel=0.10)


def test_analytic_psd_of_double_differentiator():
    s = control.tf("s")
    f = np.array([3.0, 0.5, 10.0])  # unsorted on purpose: order must be kept
    s0 = 2e-6
    out = spectra.analytic_acceleration_psd(s**2, f, s0)
    np.testing.assert_allclose(out, (2 * np.pi * f) ** 4 * s0, rtol=1e-12)


def test_analytic_psd_eq17_and_mimo_selection():
    # 1-DOF body on a spring k to the track and a skyhook damper c, state [z_b, dz_b/dt]:
    # z_b/z_t = H(s) = k/(m s² + c s + k); outputs [body displacement, body acceleration].
    m, c, k = 1000.0, 2000.0, 4e5
    a_mat = np.array([[0.0, 1.0], [-k / m, -c / m]])
    mimo = control.ss(a_mat, [[0.0], [k / m]], [[1.0, 0.0], [-k / m, -c / m]], [[0.0], [k / m]])
    h = control.tf([k], [m, c, k])
    f = np.linspace(0.5, 20.0, 40)
    w = 2 * np.pi * f
    h_f = np.asarray(h(1j * w)).reshape(-1)
    a_rough, v = 1e-6, 150.0
    out = spectra.analytic_acceleration_psd(mimo, f, spectra.track_displacement_psd_hz(f, a_rough, v), output=1)
    # Paper eq. 17 in consistent form: 2π A V |jω H|² in (m/s²)²/Hz (docs/reference.md §3.2)
    np.testing.assert_allclose(out, 2 * np.pi * a_rough * v * np.abs(1j * w * h_f) ** 2, rtol=1e-9)
    disp = spectra.analytic_acceleration_psd(mimo, f, 1.0, output=0)
    np.testing.assert_allclose(disp, np.abs(h_f) ** 2, rtol=1e-9)


def test_analytic_psd_discrete_time():
    dt = 0.01
    delay = control.tf([1.0], [1.0, 0.0], dt)  # z^-1: unit magnitude
    out = spectra.analytic_acceleration_psd(delay, [1.0, 10.0], 3.0)
    np.testing.assert_allclose(out, [3.0, 3.0])
    with pytest.raises(ValueError, match="Nyquist"):
        spectra.analytic_acceleration_psd(delay, [60.0], 1.0)
