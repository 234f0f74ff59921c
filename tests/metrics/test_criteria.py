"""Tests for hyperloop_env.metrics.criteria: comfort curves, weightings, Sperling, peaks."""

import math

import numpy as np
import pytest
import scipy.signal

from hyperloop_env.metrics import criteria
from hyperloop_env.metrics.criteria import ComfortCurve


# --- ISO 2631-1 Wk / ISO 2631-4 (EN 12299) Wb -------------------------------------------

WK_CHECK = {1.0: 0.482, 4.0: 0.967, 6.3: 1.054, 20.0: 0.636}  # docs/reference.md §4


@pytest.mark.parametrize("f_hz, expected", sorted(WK_CHECK.items()))
def test_wk_magnitude_check_values(f_hz, expected):
    assert criteria.weighting_magnitude(f_hz, "wk") == pytest.approx(expected, abs=0.005)


def test_wk_transfer_function_matches_magnitude():
    sys = criteria.iso2631_wk_tf()
    f = np.array(sorted(WK_CHECK))
    h = np.asarray(sys(2j * np.pi * f)).reshape(-1)
    np.testing.assert_allclose(np.abs(h), [WK_CHECK[x] for x in f], atol=0.005)
    assert sys.ninputs == 1 and sys.noutputs == 1 and sys.isctime()


# ISO 8041-1:2017 Annex B, Table B.1: design-goal factors of Wb (the ISO 2631-4 weighting EN 12299
# uses for the vertical axis) at the true one-third-octave centres 10^(n/10) Hz, printed to 4
# significant figures (transcribed in jmrplens/phonometry tests/reference_data/vibration.py,
# ISO8041_1_ANNEX_B_FACTORS["Wb"]; docs/reference.md §4 "Wb").
WB_TABLE_B1 = (
    (-10, 0.02494), (-9, 0.03941), (-8, 0.06198), (-7, 0.09645), (-6, 0.1464), (-5, 0.2113),
    (-4, 0.2800), (-3, 0.3347), (-2, 0.3666), (-1, 0.3808), (0, 0.3853), (1, 0.3864), (2, 0.3916),
    (3, 0.4168), (4, 0.4960), (5, 0.6653), (6, 0.8850), (7, 1.026), (8, 1.054), (9, 1.026),
    (10, 0.9745), (11, 0.9042), (12, 0.8144), (13, 0.7088), (14, 0.5973), (15, 0.4906), (16, 0.3950),
    (17, 0.3118), (18, 0.2389), (19, 0.1734), (20, 0.1154), (21, 0.06929), (22, 0.03818),
    (23, 0.01999), (24, 0.01020), (25, 0.005154), (26, 0.002591),
)


def _half_unit_4_sig(x: float) -> float:
    """Half a unit in the 4th significant figure: the rounding of a 4-figure table entry."""
    return 0.5 * 10.0 ** (math.floor(math.log10(x)) - 3)


def test_wb_magnitude_matches_iso8041_table_b1():
    # The table is exact to its print: |Wb| from the parameters must round to every printed
    # factor, so the tolerance is the print rounding itself (half a unit in the 4th figure,
    # 0.02-0.05 % relative), over 0.1-400 Hz, 37 frequencies. The previous parameter set
    # (Q4 0.63, Q5 = Q6 0.8) was off by up to 11 % (0.9 dB at 12.5 Hz).
    f = np.array([10.0 ** (n / 10) for n, _ in WB_TABLE_B1])
    table = np.array([v for _, v in WB_TABLE_B1])
    got = criteria.weighting_magnitude(f, "wb")
    tol = np.array([_half_unit_4_sig(v) for v in table])
    assert np.all(np.abs(got - table) <= tol + 1e-12), np.c_[f, table, got][np.abs(got - table) > tol]


def test_wb_reference_value_and_plateaus():
    # ISO 8041 Table 1 reference point of Wb: 0.8126 at 100 rad/s (15.915 Hz).
    assert criteria.weighting_magnitude(100 / (2 * np.pi), "wb") == pytest.approx(0.8126, abs=5e-5)
    # K = 1.024 with the (w5/w6)^2 factor: 0.4 between the high-pass and the upward step,
    # 1.024 well above it (the low-pass corners at 16 Hz and 100 Hz removed).
    p = criteria._weighting_params("wb")
    assert p["gain"] * (p["f5"] / p["f6"]) ** 2 == pytest.approx(0.4)
    h = np.asarray(criteria.en12299_wb_tf()(2j * np.pi * 8.0)).reshape(-1)
    assert abs(h[0]) == pytest.approx(criteria.weighting_magnitude(8.0, "wb"), rel=1e-9)


@pytest.mark.parametrize("kind", ["wk", "wb"])
def test_digital_weighting_matches_analytic_at_200hz(kind):
    fs = 200.0
    f = np.linspace(1.0, 20.0, 77)
    _, h = scipy.signal.sosfreqz(criteria.weighting_sos(kind, fs), worN=f, fs=fs)
    np.testing.assert_allclose(np.abs(h), criteria.weighting_magnitude(f, kind), rtol=0.03)


def test_lowpass_stage_dropped_at_or_below_twice_f2():
    assert criteria.weighting_sos("wk", 200.0).shape == (3, 6)  # Hl dropped: f2 = Nyquist
    assert criteria.weighting_sos("wk", 1000.0).shape == (4, 6)
    f = np.linspace(1.0, 20.0, 20)
    _, h = scipy.signal.sosfreqz(criteria.weighting_sos("wk", 1000.0), worN=f, fs=1000.0)
    np.testing.assert_allclose(np.abs(h), criteria.weighting_magnitude(f), rtol=0.005)


def test_weighting_rejects_bad_input():
    with pytest.raises(ValueError, match="kind"):
        criteria.weighting_magnitude(1.0, "wz")
    with pytest.raises(ValueError, match="too low"):
        criteria.weighting_sos("wk", 20.0)


def test_weighted_rms_of_a_sinusoid():
    fs, f0, a = 200.0, 4.0, 0.5
    t = np.arange(int(60 * fs)) / fs
    x = a * np.sin(2 * np.pi * f0 * t)
    expected = a / math.sqrt(2) * criteria.weighting_magnitude(f0)
    # skip the start-up transient of the 0.4 Hz high-pass
    assert criteria.weighted_rms(x, fs, skip_s=10.0) == pytest.approx(expected, rel=0.01)
    batch = criteria.weighted_rms(np.stack([x, 2 * x]), fs, skip_s=10.0)
    np.testing.assert_allclose(batch, [expected, 2 * expected], rtol=0.01)


@pytest.mark.parametrize(
    "rms, label",
    [
        (0.0, "not uncomfortable"),
        (0.315, "not uncomfortable"),
        (0.4, "a little uncomfortable"),
        (0.6, "a little uncomfortable"),  # overlap 0.5-0.63: the lower band wins
        (0.7, "fairly uncomfortable"),
        (1.2, "uncomfortable"),
        (2.2, "very uncomfortable"),
        (2.6, "extremely uncomfortable"),
    ],
)
def test_iso2631_comfort_class(rms, label):
    assert criteria.iso2631_comfort_class(rms) == label


def test_iso2631_comfort_class_rejects_nan_and_negative():
    for bad in (math.nan, -0.1):
        with pytest.raises(ValueError, match="rms_m_s2"):
            criteria.iso2631_comfort_class(bad)


# --- UTACV curve -------------------------------------------------------------


def test_utacv_default_levels():
    curve = criteria.utacv_curve()
    assert curve.limit(0.5) == pytest.approx(8.0e-4, rel=0.10)
    assert curve.limit(10.0) == pytest.approx(2.0e-5, rel=0.10)
    # flat below 1 Hz and from 6.3 to 26 Hz, f^-2 in between, f^2 above
    np.testing.assert_allclose(curve.limit([0.2, 0.9]), 8.0e-4, rtol=0.01)
    np.testing.assert_allclose(curve.limit([7.0, 15.0, 25.0]), 2.0e-5, rtol=0.02)
    assert curve.limit(4.0) / curve.limit(2.0) == pytest.approx(0.25, rel=1e-6)
    assert curve.limit(80.0) / curve.limit(40.0) == pytest.approx(4.0, rel=1e-6)
    assert "0.0283" in curve.provenance and "docs/reference.md" in curve.provenance


def test_utacv_rational_form_is_the_textbook_fit():
    curve = criteria.utacv_curve(form="rational")
    f = np.array([0.5, 3.0, 10.0, 50.0])
    s = 2j * np.pi * f
    fit = np.abs(0.0283 * (s / 39.6 + 1) * (s / 163.3 + 1) / (s / 6.28 + 1)) ** 2
    np.testing.assert_allclose(curve.limit(f), fit, rtol=1e-3)


def test_comfort_curve_loglog_interpolation_and_range():
    curve = ComfortCurve.from_arrays([1.0, 10.0], [1e-3, 1e-5], name="test")
    assert curve.limit(math.sqrt(10.0)) == pytest.approx(1e-4, rel=1e-12)  # f^-2 power law
    with pytest.raises(ValueError, match=r"\[1, 10\] Hz"):
        curve.limit(20.0)
    assert not curve.frequencies_hz.flags.writeable


@pytest.mark.parametrize(
    "freqs, limits, message",
    [
        ([1.0, 2.0, 2.0], [1.0, 1.0, 1.0], "strictly increasing"),
        ([3.0, 2.0, 4.0], [1.0, 1.0, 1.0], "strictly increasing"),
        ([0.0, 1.0, 2.0], [1.0, 1.0, 1.0], "frequencies_hz must be positive"),
        ([-1.0, 1.0, 2.0], [1.0, 1.0, 1.0], "frequencies_hz must be positive"),
        ([1.0, 2.0, 3.0], [1.0, 0.0, 1.0], "psd_limit_g2_per_hz must be positive"),
        ([1.0, 2.0, 3.0], [1.0, np.nan, 1.0], "psd_limit_g2_per_hz must be finite"),
        ([1.0, 2.0, 3.0], [1.0, 1.0], "same length"),
        ([1.0], [1.0], "at least 2"),
        ([[1.0, 2.0]], [[1.0, 2.0]], "1-D"),
    ],
)
def test_comfort_curve_from_arrays_rejects_bad_input(freqs, limits, message):
    with pytest.raises(ValueError, match=message):
        ComfortCurve.from_arrays(freqs, limits, name="mine")


# --- Sperling ----------------------------------------------------------------


def _sperling_by_hand(f, g_m2_s4_per_hz):
    """Independent implementation of docs/reference.md §4: B(f), Wz = [2 ∫ B² G df]^0.15, G in (cm/s²)²/Hz."""
    b = 0.588 * np.sqrt((1.911 * f**2 + (0.25 * f**2) ** 2)
                        / ((1 - 0.277 * f**2) ** 2 + (1.563 * f - 0.0368 * f**3) ** 2))
    g_cm = g_m2_s4_per_hz * 100.0**2
    return (2.0 * np.trapezoid(b**2 * g_cm, f)) ** 0.15


def test_sperling_flat_psd_matches_hand_computation():
    f = np.linspace(0.5, 30.0, 2000)
    g = np.full_like(f, 1e-4)  # (m/s²)²/Hz, about 0.054 m/s² rms over the band
    assert criteria.sperling_wz(f, g) == pytest.approx(_sperling_by_hand(f, g), rel=1e-9)
    # the band option restricts the integral to the same thing
    f_wide = np.linspace(0.0, 50.0, 5001)
    wz_band = criteria.sperling_wz(f_wide, np.full_like(f_wide, 1e-4), band_hz=(0.5, 30.0))
    keep = (f_wide >= 0.5) & (f_wide <= 30.0)
    assert wz_band == pytest.approx(_sperling_by_hand(f_wide[keep], np.full(keep.sum(), 1e-4)), rel=1e-9)


def test_sperling_single_tone_form():
    # A narrow PSD carrying variance a²/2 at f0 gives Sperling's tone form (a B(f0))^0.3.
    a_m_s2, f0 = 0.2, 4.0
    f = np.linspace(f0 - 0.01, f0 + 0.01, 201)
    g = np.full_like(f, (a_m_s2**2 / 2) / 0.02)
    expected = (a_m_s2 * 100.0 * criteria.sperling_weighting(f0)) ** 0.3
    assert criteria.sperling_wz(f, g) == pytest.approx(expected, rel=1e-4)


def test_sperling_rejects_bad_grid():
    with pytest.raises(ValueError, match="increasing"):
        criteria.sperling_wz([1.0, 0.5, 2.0], [1.0, 1.0, 1.0])


# --- peak limits -------------------------------------------------------------


def test_peak_limits():
    assert criteria.PEAK_ACCEL_UP_LIMIT_G == 0.30
    assert criteria.PEAK_ACCEL_DOWN_LIMIT_G == -0.20
    assert criteria.PEAK_ACCEL_UP_LIMIT_M_S2 == pytest.approx(0.30 * 9.80665)
    assert criteria.PEAK_ACCEL_DOWN_LIMIT_M_S2 == pytest.approx(-0.20 * 9.80665)
