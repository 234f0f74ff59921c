"""Ride-comfort criteria as data: the UTACV PSD limit, the ISO 2631-1 Wk and
ISO 2631-4 / EN 12299 Wb frequency weightings, EN 12299 continuous comfort, the
Sperling ride index and peak-acceleration limits.

Pure functions on arrays; no environment, no plotting. Everything here is cited
to ``docs/reference.md`` section 4 (the project's checked list of criteria), which
records where each curve comes from and how confident we are in it.

Units
-----
Accelerations are in m/s² unless the name says otherwise. ``g`` as a *unit*
(UTACV PSD in g²/Hz, peak limits in g) is standard gravity
``STANDARD_GRAVITY_M_S2 = 9.80665`` m/s² (``scipy.constants.g``), not the local
gravity used by the physics parameters; the difference (0.03 %) is far below the
uncertainty of the criteria.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np
import scipy.constants
import scipy.integrate
import scipy.signal

__all__ = [
    "STANDARD_GRAVITY_M_S2",
    "PEAK_ACCEL_UP_LIMIT_G",
    "PEAK_ACCEL_DOWN_LIMIT_G",
    "PEAK_ACCEL_UP_LIMIT_M_S2",
    "PEAK_ACCEL_DOWN_LIMIT_M_S2",
    "UTACV_PROVENANCE",
    "ComfortCurve",
    "utacv_curve",
    "iso2631_wk_tf",
    "en12299_wb_tf",
    "weighting_tf",
    "weighting_magnitude",
    "weighting_sos",
    "weighted_rms",
    "EN12299_WINDOW_S",
    "continuous_comfort",
    "ISO2631_COMFORT_BANDS",
    "iso2631_comfort_class",
    "sperling_weighting",
    "sperling_wz",
]

STANDARD_GRAVITY_M_S2: float = scipy.constants.g  # 9.80665, the unit "g"

# Peak vertical acceleration limits for maglev passengers, US DOT/Volpe 1994
# (docs/reference.md §4 "Others"). Positive = upward acceleration of the body.
PEAK_ACCEL_UP_LIMIT_G: float = 0.30
PEAK_ACCEL_DOWN_LIMIT_G: float = -0.20
PEAK_ACCEL_UP_LIMIT_M_S2: float = PEAK_ACCEL_UP_LIMIT_G * STANDARD_GRAVITY_M_S2
PEAK_ACCEL_DOWN_LIMIT_M_S2: float = PEAK_ACCEL_DOWN_LIMIT_G * STANDARD_GRAVITY_M_S2


# ---------------------------------------------------------------------------
# PSD comfort curves (UTACV)
# ---------------------------------------------------------------------------

UTACV_PROVENANCE = (
    "UTACV vertical ride-comfort limit (US DOT Urban Tracked Air Cushion Vehicle "
    "specification), docs/reference.md §4. The original tables were not found; the one numeric "
    "source is a control textbook's fit of the TACV curve as a bound on the square root of "
    "the vertical acceleration PSD, 1/W1(s) = 0.0283 (s/39.6 + 1)(s/163.3 + 1)/(s/6.28 + 1) "
    "(s in rad/s: corners at 1.0, 6.3 and 26 Hz), with |1/W1| read in g/sqrt(Hz) and squared "
    "to give a PSD limit in g^2/Hz. Shape sound; the absolute level is an inference (it "
    "integrates to about 0.04 g rms over 0-20 Hz)."
)

# Corner frequencies of the textbook fit [rad/s] (docs/reference.md §4).
_UTACV_GAIN_G_PER_SQRT_HZ = 0.0283
_UTACV_POLE_RAD_S = 6.28
_UTACV_ZEROS_RAD_S = (39.6, 163.3)


@dataclass(frozen=True, eq=False)
class ComfortCurve:
    """An acceleration-PSD limit as tabulated data.

    Attributes
    ----------
    name : str
        Label for reports and plots.
    frequencies_hz : ndarray, shape (N,)
        Strictly increasing, positive frequencies [Hz].
    psd_limit_g2_per_hz : ndarray, shape (N,)
        One-sided acceleration PSD limit [g²/Hz] at ``frequencies_hz``.
    provenance : str
        Where the curve comes from and how far it can be trusted.

    Build user curves with :meth:`from_arrays`, which validates the data.
    """

    name: str
    frequencies_hz: np.ndarray
    psd_limit_g2_per_hz: np.ndarray
    provenance: str

    def __post_init__(self):
        f = np.array(self.frequencies_hz, dtype=np.float64)
        p = np.array(self.psd_limit_g2_per_hz, dtype=np.float64)
        _validate_curve(self.name, f, p)
        f.setflags(write=False)
        p.setflags(write=False)
        object.__setattr__(self, "frequencies_hz", f)
        object.__setattr__(self, "psd_limit_g2_per_hz", p)

    @classmethod
    def from_arrays(cls, frequencies_hz, psd_limit_g2_per_hz, name: str = "custom", provenance: str = "user supplied"):
        """Build a curve from user data, rejecting impossible input with a ``ValueError``.

        Parameters
        ----------
        frequencies_hz : array_like, shape (N,), N >= 2
            Positive, strictly increasing frequencies [Hz].
        psd_limit_g2_per_hz : array_like, shape (N,)
            Positive, finite PSD limit [g²/Hz].
        name, provenance : str
            Label and source description.
        """
        return cls(name, frequencies_hz, psd_limit_g2_per_hz, provenance)

    def limit(self, f_hz) -> np.ndarray:
        """PSD limit [g²/Hz] at ``f_hz`` (any shape), interpolated linearly in log-log.

        Log-log because comfort curves are straight lines (power laws) on the
        log-log axes they are drawn on. Frequencies outside the tabulated range
        raise ``ValueError`` rather than being silently extrapolated.
        """
        f = np.asarray(f_hz, dtype=np.float64)
        lo, hi = self.frequencies_hz[0], self.frequencies_hz[-1]
        # A little tolerance so the curve's own end points survive float round-off.
        if np.any(~np.isfinite(f)):
            raise ValueError(f"ComfortCurve {self.name!r}: frequencies must be finite (no NaN or inf)")
        if np.any(f < lo * (1 - 1e-12)) or np.any(f > hi * (1 + 1e-12)):
            raise ValueError(
                f"ComfortCurve {self.name!r}: frequencies must lie in [{lo:g}, {hi:g}] Hz, "
                f"got values in [{f.min():g}, {f.max():g}] Hz"
            )
        logf = np.log(np.clip(f, lo, hi))
        return np.exp(np.interp(logf, np.log(self.frequencies_hz), np.log(self.psd_limit_g2_per_hz)))


def _validate_curve(name, f, p):
    if f.ndim != 1 or p.ndim != 1:
        raise ValueError(f"ComfortCurve {name!r}: frequencies_hz and psd_limit_g2_per_hz must be 1-D, "
                         f"got shapes {f.shape} and {p.shape}")
    if f.shape != p.shape:
        raise ValueError(f"ComfortCurve {name!r}: frequencies_hz and psd_limit_g2_per_hz must have the same "
                         f"length, got {f.size} and {p.size}")
    if f.size < 2:
        raise ValueError(f"ComfortCurve {name!r}: need at least 2 points, got {f.size}")
    if not np.all(np.isfinite(f)):
        raise ValueError(f"ComfortCurve {name!r}: frequencies_hz must be finite (no NaN or inf)")
    if np.any(f <= 0):
        raise ValueError(f"ComfortCurve {name!r}: frequencies_hz must be positive, got minimum {f.min():g} Hz")
    if np.any(np.diff(f) <= 0):
        i = int(np.argmax(np.diff(f) <= 0))
        raise ValueError(f"ComfortCurve {name!r}: frequencies_hz must be strictly increasing, "
                         f"but f[{i + 1}] = {f[i + 1]:g} <= f[{i}] = {f[i]:g}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"ComfortCurve {name!r}: psd_limit_g2_per_hz must be finite (no NaN or inf)")
    if np.any(p <= 0):
        raise ValueError(f"ComfortCurve {name!r}: psd_limit_g2_per_hz must be positive, got minimum {p.min():g}")


def utacv_curve(f_min: float = 0.1, f_max: float = 100.0, n: int = 400, form: str = "asymptotic") -> ComfortCurve:
    """Default UTACV vertical limit (docs/reference.md §4), tabulated on a log grid.

    From the textbook fit ``1/W1(s) = 0.0283 (s/39.6 + 1)(s/163.3 + 1)/(s/6.28 + 1)``
    (s in rad/s; corners at 1.0, 6.3 and 26 Hz), read in g/√Hz and squared to g²/Hz.

    ``form="asymptotic"`` (default) takes the fit's straight-line (Bode
    asymptote) form: 8.0e-4 g²/Hz flat below 1 Hz, falling as f⁻² to 6.3 Hz,
    flat at 2.0e-5 g²/Hz from 6.3 to 26 Hz, rising as f² above. That is the
    piecewise power law docs/reference.md §4 describes, and the shape a comfort
    criterion is drawn in; the rational W1 is a smooth fit to it for loop
    shaping. ``form="rational"`` gives ``|1/W1(j2πf)|²`` itself, which rounds
    the corners: 0.8x the straight line at 0.5 Hz, 0.51x at 1 Hz, 2.1x at
    6.3 Hz, 1.6x at 10 Hz. Both integrate to about 0.041 g r.m.s. over 0–20 Hz.

    Parameters
    ----------
    f_min, f_max : float
        Tabulated range [Hz], ``0 < f_min < f_max``.
    n : int
        Number of log-spaced points (>= 2). The asymptotic form is exact under
        log-log interpolation (its corners are added to the grid); for the
        rational form 400 points keep the interpolation error below 0.1 %.
    form : {"asymptotic", "rational"}
    """
    if not (0 < f_min < f_max) or n < 2:
        raise ValueError(f"utacv_curve: need 0 < f_min < f_max and n >= 2, got {f_min}, {f_max}, {n}")
    f = np.geomspace(f_min, f_max, int(n))
    k = _UTACV_GAIN_G_PER_SQRT_HZ
    if form == "asymptotic":
        corners_hz = np.array([_UTACV_POLE_RAD_S, *_UTACV_ZEROS_RAD_S]) / (2 * np.pi)
        f = np.union1d(f, corners_hz[(corners_hz > f_min) & (corners_hz < f_max)])
        w = 2 * np.pi * f
        bound = k * np.ones_like(w)
        for wz in _UTACV_ZEROS_RAD_S:
            bound = bound * np.maximum(1.0, w / wz)
        bound = bound / np.maximum(1.0, w / _UTACV_POLE_RAD_S)
        name = "UTACV vertical"
    elif form == "rational":
        s = 2j * np.pi * f
        bound = np.abs(k * (s / _UTACV_ZEROS_RAD_S[0] + 1) * (s / _UTACV_ZEROS_RAD_S[1] + 1) / (s / _UTACV_POLE_RAD_S + 1))
        name = "UTACV vertical (rational fit)"
    else:
        raise ValueError(f"utacv_curve: form must be 'asymptotic' or 'rational', got {form!r}")
    provenance = UTACV_PROVENANCE + f" Tabulated form: {form}."
    return ComfortCurve(name, f, bound**2, provenance)


# ---------------------------------------------------------------------------
# Frequency weightings: ISO 2631-1 Wk, ISO 2631-4 / EN 12299 Wb (docs/reference.md §4)
# ---------------------------------------------------------------------------

_Q_BUTTER = 1.0 / math.sqrt(2.0)

# f1 high-pass, f2 low-pass (band limits), f3/f4 acceleration-velocity transition,
# f5/f6 upward step. "hs_scale" is the (ω5/ω6)² factor of ISO 2631-1 / ISO 8041, which makes the
# step's gain 1 above f6 (the overall gain K then sets the high-frequency plateau).
_WEIGHTINGS = {
    # ISO 2631-1:1997 Wk (vertical, seated/standing), docs/reference.md §4
    "wk": dict(f1=0.4, f2=100.0, f3=12.5, f4=12.5, q4=0.63, f5=2.37, q5=0.91, f6=3.35, q6=0.91,
               gain=1.0, hs_scale=True),
    # ISO 2631-4:2001 / ISO 8041 Wb (vertical, guided transport; the weighting EN 12299 applies to
    # the vertical axis), docs/reference.md §4 "Wb". K = 1.024 with the (ω5/ω6)² factor, i.e. 0.4
    # below the upward step and 1.024 above it; checked against the ISO 8041-1 Table B.1 factors.
    "wb": dict(f1=0.4, f2=100.0, f3=16.0, f4=16.0, q4=0.55, f5=2.5, q5=0.9, f6=4.0, q6=0.95,
               gain=1.024, hs_scale=True),
}


def _weighting_params(kind: str) -> dict:
    key = str(kind).lower()
    if key not in _WEIGHTINGS:
        raise ValueError(f"weighting kind must be one of {sorted(_WEIGHTINGS)}, got {kind!r}")
    return _WEIGHTINGS[key]


def _weighting_stages(kind: str):
    """Stages ``(name, num, den, prewarp_hz)`` in s (descending powers), and the gain.

    H = gain · Hh · Hl · Ht · Hs (docs/reference.md §4). ``prewarp_hz`` is the stage's
    characteristic frequency, where the digital version is made exact.
    """
    p = _weighting_params(kind)
    w = {k: 2 * math.pi * p[k] for k in ("f1", "f2", "f3", "f4", "f5", "f6")}
    w1, w2, w3, w4, w5, w6 = (w[k] for k in ("f1", "f2", "f3", "f4", "f5", "f6"))
    hs_scale = (w5 / w6) ** 2 if p["hs_scale"] else 1.0
    stages = [
        # Hh = s² / (s² + ω1 s/Q1 + ω1²): band-limiting high-pass
        ("Hh", [1.0, 0.0, 0.0], [1.0, w1 / _Q_BUTTER, w1**2], p["f1"]),
        # Hl = ω2² / (s² + ω2 s/Q2 + ω2²): band-limiting low-pass
        ("Hl", [w2**2], [1.0, w2 / _Q_BUTTER, w2**2], p["f2"]),
        # Ht = (1 + s/ω3) / (1 + s/(Q4 ω4) + s²/ω4²): acceleration-velocity transition
        ("Ht", [1.0 / w3, 1.0], [1.0 / w4**2, 1.0 / (p["q4"] * w4), 1.0], p["f4"]),
        # Hs = scale · (1 + s/(Q5 ω5) + s²/ω5²) / (1 + s/(Q6 ω6) + s²/ω6²): upward step
        ("Hs", [hs_scale / w5**2, hs_scale / (p["q5"] * w5), hs_scale],
         [1.0 / w6**2, 1.0 / (p["q6"] * w6), 1.0], math.sqrt(p["f5"] * p["f6"])),
    ]
    return stages, p["gain"]


def weighting_tf(kind: str = "wk") -> control.TransferFunction:
    """Analytic weighting ``H(s)`` as a python-control transfer function.

    Parameters
    ----------
    kind : {"wk", "wb"}
        ISO 2631-1 Wk or ISO 2631-4 / EN 12299 Wb (docs/reference.md §4).

    Returns
    -------
    control.TransferFunction
        SISO, continuous time, from acceleration to weighted acceleration
        (dimensionless gain).
    """
    stages, gain = _weighting_stages(kind)
    sys = control.tf([gain], [1.0])
    for _, num, den, _ in stages:
        sys = sys * control.tf(num, den)
    return sys


def iso2631_wk_tf() -> control.TransferFunction:
    """ISO 2631-1 Wk vertical weighting ``Hh·Hl·Ht·Hs`` (docs/reference.md §4).

    Check values: ``|Wk|`` = 0.482 at 1 Hz, 0.967 at 4 Hz, 1.054 at 6.3 Hz,
    0.636 at 20 Hz.
    """
    return weighting_tf("wk")


def en12299_wb_tf() -> control.TransferFunction:
    """Wb vertical weighting of ISO 2631-4 / ISO 8041, used by EN 12299 (docs/reference.md §4).

    Check values (ISO 8041-1:2017 Table B.1, at 10^(n/10) Hz): ``|Wb|`` = 0.3853 at
    1 Hz, 0.885 at 3.98 Hz, 1.054 at 6.31 Hz (the peak), 0.8144 at 15.85 Hz.
    """
    return weighting_tf("wb")


def weighting_magnitude(f_hz, kind: str = "wk") -> np.ndarray:
    """``|H(j 2π f)|`` of the analytic weighting; same shape as ``f_hz`` [Hz]."""
    f = np.asarray(f_hz, dtype=np.float64)
    s = 2j * np.pi * f
    stages, gain = _weighting_stages(kind)
    h = np.full(f.shape, gain, dtype=complex)
    for _, num, den, _ in stages:
        h = h * np.polyval(num, s) / np.polyval(den, s)
    return np.abs(h)


def _includes_lowpass(fs_hz: float, f2_hz: float) -> bool:
    return fs_hz > 2.0 * f2_hz


def weighting_sos(kind: str = "wk", fs_hz: float = 200.0) -> np.ndarray:
    """Digital weighting filter as second-order sections, for ``scipy.signal.sosfilt``.

    Each analog stage (Hh, Hl, Ht, Hs) is mapped separately with the bilinear
    transform (``scipy.signal.bilinear``), prewarped at that stage's
    characteristic frequency (f1, f2, f4 and √(f5 f6)), so each corner lands
    at the right digital frequency; one stage is one biquad.

    The band-limiting low-pass Hl (f2 = 100 Hz) is dropped when
    ``fs_hz <= 2 f2``: f2 then lies at or above the Nyquist frequency, where the
    prewarping ``tan(π f2/fs)`` diverges, and a sampled signal has no content
    above fs/2 anyway, so sampling already band-limits it. Over the comfort band
    the omission is negligible (``|Hl| >= 0.9992`` up to 20 Hz).

    The bilinear map still compresses frequencies between the prewarp points:
    against the analytic Wk over 1–20 Hz the magnitude is within 2 % at
    fs = 200 Hz (the env's control rate), 0.3 % at 500 Hz, but 8 % at 100 Hz.

    Parameters
    ----------
    kind : {"wk", "wb"}
    fs_hz : float
        Sampling rate [Hz]; must exceed twice the highest remaining stage
        frequency (2 · 16 Hz for Wb).

    Returns
    -------
    ndarray, shape (n_sections, 6)
        ``[b0, b1, b2, 1, a1, a2]`` rows; the overall gain is in the first row.
    """
    if not (fs_hz > 0 and math.isfinite(fs_hz)):
        raise ValueError(f"weighting_sos: fs_hz must be a positive number, got {fs_hz!r}")
    stages, gain = _weighting_stages(kind)
    f2 = _weighting_params(kind)["f2"]
    rows = []
    for name, num, den, f0 in stages:
        if name == "Hl" and not _includes_lowpass(fs_hz, f2):
            continue
        if f0 >= fs_hz / 2:
            raise ValueError(f"weighting_sos: fs_hz = {fs_hz:g} Hz is too low for stage {name} at {f0:g} Hz "
                             f"(need fs_hz > {2 * f0:g} Hz)")
        w0 = 2 * math.pi * f0
        # Prewarp: choose the bilinear "fs" so analog w0 maps exactly to digital w0 at fs_hz.
        fs_warp = w0 / (2.0 * math.tan(w0 / (2.0 * fs_hz)))
        b, a = scipy.signal.bilinear(num, den, fs=fs_warp)
        b = np.concatenate([np.zeros(3 - b.size), b]) if b.size < 3 else b
        a = np.concatenate([np.zeros(3 - a.size), a]) if a.size < 3 else a
        rows.append(np.concatenate([b / a[0], a / a[0]]))
    sos = np.array(rows)
    sos[0, :3] *= gain
    return sos


def weighted_rms(acc_m_s2, fs_hz: float, kind: str = "wk", skip_s: float = 0.0, axis: int = -1):
    """Frequency-weighted r.m.s. acceleration a_w [m/s²] (ISO 2631-1 running in time).

    The signal is filtered with :func:`weighting_sos` from rest (zero initial
    state), then the r.m.s. is taken over all samples after ``skip_s``. The
    default keeps every sample: episodes start from equilibrium, so the filter's
    start-up transient is the true response to the signal. Pass ``skip_s`` (for
    example a few 1/f1 = 2.5 s) when the record starts mid-motion.

    Parameters
    ----------
    acc_m_s2 : array_like, shape (..., T, ...)
        Acceleration [m/s²], time along ``axis``.
    fs_hz : float
        Sampling rate [Hz].
    kind : {"wk", "wb"}
    skip_s : float
        Initial time [s] left out of the r.m.s.

    Returns
    -------
    float or ndarray
        Weighted r.m.s. [m/s²], shape of ``acc_m_s2`` without ``axis``.
    """
    x = np.asarray(acc_m_s2, dtype=np.float64)
    n_skip = int(round(skip_s * fs_hz))
    if skip_s < 0 or n_skip >= x.shape[axis]:
        raise ValueError(f"weighted_rms: skip_s must be >= 0 and shorter than the signal, got {skip_s} s "
                         f"for {x.shape[axis]} samples at {fs_hz} Hz")
    y = scipy.signal.sosfilt(weighting_sos(kind, fs_hz), x, axis=axis)
    y = np.take(y, np.arange(n_skip, y.shape[axis]), axis=axis)
    return np.sqrt(np.mean(y**2, axis=axis))


#: EN 12299 continuous comfort: r.m.s. over a moving 5 s window (docs/reference.md §4).
EN12299_WINDOW_S: float = 5.0


def continuous_comfort(acc_m_s2, fs_hz: float, window_s: float = EN12299_WINDOW_S, kind: str = "wb",
                       step_s: float | None = None, axis: int = -1) -> np.ndarray:
    """EN 12299 continuous comfort: r.m.s. [m/s²] of the weighted acceleration over a moving window.

    The vertical index C_Cz(t) is the r.m.s. of the Wb-weighted vertical floor acceleration over
    the ``window_s`` = 5 s before t (docs/reference.md §4 records the sources and what the model
    lacks). The signal is weighted from rest, as in :func:`weighted_rms`; window k covers samples
    ``[k·step, k·step + n)``, n = round(window_s · fs_hz), and only whole windows count. So a
    record exactly one window long gives one value, equal to :func:`weighted_rms` of the record,
    and a shorter one gives none (an empty last axis).

    Parameters
    ----------
    acc_m_s2 : array_like, shape (..., T, ...)
        Acceleration [m/s²], time along ``axis``.
    fs_hz : float
        Sampling rate [Hz].
    window_s : float
        Window length [s] (EN 12299: 5 s).
    kind : {"wb", "wk"}
        Weighting (Wb for the vertical axis).
    step_s : float, optional
        Time between window starts [s], rounded to whole samples; default: every sample.
    axis : int
        Time axis of ``acc_m_s2``.

    Returns
    -------
    ndarray, shape (..., n_windows)
        The window r.m.s. values, time last (``axis`` removed, windows appended).
    """
    x = np.moveaxis(np.asarray(acc_m_s2, dtype=np.float64), axis, -1)
    n = int(round(window_s * fs_hz))
    if not (window_s > 0 and n >= 1):
        raise ValueError(f"continuous_comfort: window_s must span at least one sample, got {window_s} s at {fs_hz} Hz")
    step = 1 if step_s is None else int(round(step_s * fs_hz))
    if step < 1:
        raise ValueError(f"continuous_comfort: step_s must be at least one sample, got {step_s} s at {fs_hz} Hz")
    T = x.shape[-1]
    if T < n:
        return np.zeros(x.shape[:-1] + (0,))
    y = scipy.signal.sosfilt(weighting_sos(kind, fs_hz), x, axis=-1)
    energy = np.concatenate([np.zeros(y.shape[:-1] + (1,)), np.cumsum(y**2, axis=-1)], axis=-1)
    starts = np.arange(0, T - n + 1, step)
    mean_square = (energy[..., starts + n] - energy[..., starts]) / n
    return np.sqrt(np.maximum(mean_square, 0.0))  # round-off can leave a tiny negative


# ISO 2631-1 Annex C comfort reactions in public transport (docs/reference.md §4):
# (lower, upper) weighted r.m.s. [m/s²]. The bands overlap by design.
ISO2631_COMFORT_BANDS = (
    ("not uncomfortable", 0.0, 0.315),
    ("a little uncomfortable", 0.315, 0.63),
    ("fairly uncomfortable", 0.5, 1.0),
    ("uncomfortable", 0.8, 1.6),
    ("very uncomfortable", 1.25, 2.5),
    ("extremely uncomfortable", 2.0, math.inf),
)


def iso2631_comfort_class(rms_m_s2: float) -> str:
    """ISO 2631-1 comfort reaction for a weighted r.m.s. acceleration [m/s²].

    The standard's bands overlap, so a rule is needed: this returns the
    *lowest* band whose upper limit is not exceeded (``rms <= upper``). So
    0.6 m/s² is "a little uncomfortable" and 2.2 m/s² "very uncomfortable";
    "extremely uncomfortable" starts above 2.5 m/s².
    """
    a = float(rms_m_s2)
    if not (a >= 0):  # also rejects NaN
        raise ValueError(f"iso2631_comfort_class: rms_m_s2 must be >= 0, got {rms_m_s2!r}")
    for label, _, upper in ISO2631_COMFORT_BANDS:
        if a <= upper:
            return label
    return ISO2631_COMFORT_BANDS[-1][0]


# ---------------------------------------------------------------------------
# Sperling ride index (docs/reference.md §4 "Others")
# ---------------------------------------------------------------------------


def sperling_weighting(f_hz) -> np.ndarray:
    """Sperling vertical weighting B(f) (f in Hz; acts on acceleration in cm/s²)."""
    f = np.asarray(f_hz, dtype=np.float64)
    num = 1.911 * f**2 + (0.25 * f**2) ** 2
    den = (1.0 - 0.277 * f**2) ** 2 + (1.563 * f - 0.0368 * f**3) ** 2
    return 0.588 * np.sqrt(num / den)


def sperling_wz(f_hz, psd_m2_s4_per_hz, band_hz: tuple[float, float] | None = None) -> float:
    """Sperling ride index ``Wz = [2 ∫ B(f)² G(f) df]^0.15`` (docs/reference.md §4).

    G is the one-sided vertical acceleration PSD in (cm/s²)²/Hz, so the input in
    (m/s²)²/Hz is multiplied by 1e4. The factor 2 turns variance into squared
    amplitude: for a sinusoid of amplitude a this gives Sperling's single-tone
    form (a·B)^0.3. Wz < 2.5 counts as very good. The integral is the trapezoid
    rule on the given grid.

    Parameters
    ----------
    f_hz : array_like, shape (N,)
        Increasing frequencies [Hz].
    psd_m2_s4_per_hz : array_like, shape (N,)
        One-sided acceleration PSD [(m/s²)²/Hz].
    band_hz : (float, float), optional
        Integrate only over ``f_lo <= f <= f_hi`` (e.g. the commonly used
        0.5–30 Hz); default: the whole grid.
    """
    f = np.asarray(f_hz, dtype=np.float64)
    g = np.asarray(psd_m2_s4_per_hz, dtype=np.float64) * 1e4  # (m/s²)² -> (cm/s²)²
    if f.ndim != 1 or f.shape != g.shape or f.size < 2:
        raise ValueError(f"sperling_wz: f_hz and psd must be 1-D of equal length >= 2, got {f.shape}, {g.shape}")
    if np.any(np.diff(f) <= 0):
        raise ValueError("sperling_wz: f_hz must be strictly increasing")
    if band_hz is not None:
        keep = (f >= band_hz[0]) & (f <= band_hz[1])
        if keep.sum() < 2:
            raise ValueError(f"sperling_wz: fewer than 2 frequencies inside band {band_hz}")
        f, g = f[keep], g[keep]
    return float((2.0 * scipy.integrate.trapezoid(sperling_weighting(f) ** 2 * g, f)) ** 0.15)
