"""Power spectral densities: estimated from signals, predicted from LTI models,
and compared with a PSD comfort curve.

Every PSD here is one-sided and per Hz (``∫ G df`` over 0..fs/2 is the variance).
Pure functions on arrays; no environment, no plotting.

Track input and eq. 17 (docs/reference.md §3.2)
------------------------------------------
The guideway roughness is ``Φ(Ω) = A/Ω²`` per rad/m in space
(:func:`hyperloop_env.model.track.roughness_psd`). Seen at speed V it is the temporal
per-Hz PSD ``G_z(f) = 2π Φ(2πf/V)/V`` (:func:`track_displacement_psd_hz`), and
the body acceleration PSD is ``|H(j2πf)|² G_z(f)`` for the LTI map H from track
displacement to body acceleration (:func:`analytic_acceleration_psd`). With
``H = s² G_s`` this is ``2π A V |jω G_s|²`` in (m/s²)²/Hz: the paper's eq. 17,
with the conversion to g²/Hz done by dividing by g² (:func:`to_g2_per_hz`),
not by g as printed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.integrate
import scipy.signal

from hyperloop_env.metrics.criteria import STANDARD_GRAVITY_M_S2, ComfortCurve, utacv_curve
from hyperloop_env.model.track import roughness_psd

__all__ = [
    "UNITS_SI",
    "UNITS_G2",
    "DEFAULT_SEGMENT_S",
    "Psd",
    "welch_psd",
    "to_g2_per_hz",
    "UtacvAssessment",
    "utacv_assessment",
    "track_displacement_psd_hz",
    "analytic_acceleration_psd",
]

UNITS_SI = "(m/s^2)^2/Hz"
UNITS_G2 = "g^2/Hz"

# 4 s segments give a 0.25 Hz bin spacing: the Hann main lobe is ±2 bins, so
# 0.5 Hz (the start of the UTACV band) is the first bin clear of the DC bin's
# main lobe, and the 3.1 Hz body mode (half-power width 2ζf ≈ 1.1 Hz) spans
# about 4 bins. Shorter segments would smear 0.5 Hz into DC; longer ones leave
# too few averages in a 10–30 s episode (a 20 s record gives 9 segments).
DEFAULT_SEGMENT_S = 4.0


@dataclass(frozen=True, eq=False)
class Psd:
    """A one-sided PSD on a frequency grid.

    Attributes
    ----------
    frequencies_hz : ndarray, shape (F,)
        Frequencies [Hz], increasing.
    psd : ndarray, shape (..., F)
        One-sided PSD, per Hz, in ``units``; leading axes are separate signals.
    units : str
        For example ``UNITS_SI`` ("(m/s^2)^2/Hz") or ``UNITS_G2`` ("g^2/Hz").
    """

    frequencies_hz: np.ndarray
    psd: np.ndarray
    units: str

    def __post_init__(self):
        f = np.asarray(self.frequencies_hz, dtype=np.float64)
        p = np.asarray(self.psd, dtype=np.float64)
        if f.ndim != 1 or p.shape[-1:] != f.shape:
            raise ValueError(f"Psd: psd's last axis must match frequencies_hz, got {p.shape} and {f.shape}")
        object.__setattr__(self, "frequencies_hz", f)
        object.__setattr__(self, "psd", p)

    @property
    def resolution_hz(self) -> float:
        """Bin spacing [Hz]."""
        return float(self.frequencies_hz[1] - self.frequencies_hz[0]) if self.frequencies_hz.size > 1 else math.nan

    def rms(self, band_hz: tuple[float, float] | None = None):
        """Square root of the PSD integrated (trapezoid) over ``band_hz`` (default: all).

        Units: the square root of ``units`` times Hz (m/s² or g for acceleration).
        """
        f, p = self.frequencies_hz, self.psd
        if band_hz is not None:
            keep = (f >= band_hz[0]) & (f <= band_hz[1])
            f, p = f[keep], p[..., keep]
        return np.sqrt(scipy.integrate.trapezoid(p, f, axis=-1))


def welch_psd(signal, fs_hz: float, segment_s: float = DEFAULT_SEGMENT_S, units: str = UNITS_SI, axis: int = -1) -> Psd:
    """One-sided Welch PSD estimate (``scipy.signal.welch``).

    Hann window (low leakage at a modest 1.5-bin noise bandwidth), 50 %
    overlap (the usual choice for Hann: nearly all the variance reduction of
    heavier overlap), the mean removed per segment, ``scaling="density"`` so
    that the PSD integrates to the variance. The
    segment length ``segment_s`` (default :data:`DEFAULT_SEGMENT_S` = 4 s, a
    0.25 Hz resolution that resolves 0.5 Hz, see its comment) is clipped to the
    signal length, so a short record gives one, coarser, periodogram instead
    of an error.

    Parameters
    ----------
    signal : array_like, shape (..., T)
        Samples along ``axis``, in the units whose square per Hz is ``units``.
    fs_hz : float
        Sampling rate [Hz].
    segment_s : float
        Welch segment length [s].
    units : str
        Label of the result (``UNITS_SI`` for accelerations in m/s²).

    Returns
    -------
    Psd
        ``frequencies_hz`` shape (nperseg//2 + 1,), ``psd`` shape (..., F) with
        the time axis moved last.
    """
    x = np.asarray(signal, dtype=np.float64)
    if not (fs_hz > 0) or not (segment_s > 0):
        raise ValueError(f"welch_psd: fs_hz and segment_s must be > 0, got {fs_hz}, {segment_s}")
    n = x.shape[axis]
    if n < 2:
        raise ValueError(f"welch_psd: need at least 2 samples, got {n}")
    nperseg = min(n, max(2, int(round(segment_s * fs_hz))))
    f, p = scipy.signal.welch(
        x, fs=fs_hz, window="hann", nperseg=nperseg, noverlap=nperseg // 2,
        detrend="constant", return_onesided=True, scaling="density", axis=axis,
    )
    if axis not in (-1, x.ndim - 1):
        p = np.moveaxis(p, axis, -1)
    return Psd(f, p, units)


def to_g2_per_hz(psd_m2_s4_per_hz):
    """Convert an acceleration PSD from (m/s²)²/Hz to g²/Hz (divide by g², g = 9.80665 m/s²).

    Accepts a :class:`Psd` (its ``units`` must be ``UNITS_SI``; returns a new Psd
    in ``UNITS_G2``) or an array (returns an array).
    """
    g2 = STANDARD_GRAVITY_M_S2**2
    if isinstance(psd_m2_s4_per_hz, Psd):
        if psd_m2_s4_per_hz.units != UNITS_SI:
            raise ValueError(f"to_g2_per_hz: expected a PSD in {UNITS_SI!r}, got {psd_m2_s4_per_hz.units!r}")
        return replace(psd_m2_s4_per_hz, psd=psd_m2_s4_per_hz.psd / g2, units=UNITS_G2)
    return np.asarray(psd_m2_s4_per_hz, dtype=np.float64) / g2


@dataclass(frozen=True)
class UtacvAssessment:
    """Result of comparing an acceleration PSD with a comfort curve.

    Attributes
    ----------
    worst_ratio : float
        max over the band of PSD / limit (> 1 means the criterion is exceeded).
    worst_frequency_hz : float
        Frequency [Hz] where that maximum occurs.
    met_up_to_hz : float
        Highest f in the band such that PSD <= limit at every PSD bin from the
        band start up to f. The band end if the criterion holds over the whole
        band; NaN if it already fails at the first bin of the band.
    band_hz : (float, float)
        The band assessed [Hz].
    curve_name : str
    """

    worst_ratio: float
    worst_frequency_hz: float
    met_up_to_hz: float
    band_hz: tuple[float, float]
    curve_name: str

    @property
    def met(self) -> bool:
        """True when the PSD is at or below the curve over the whole band."""
        return self.worst_ratio <= 1.0


def utacv_assessment(psd_g2: Psd, curve: ComfortCurve | None = None, band: tuple[float, float] = (0.5, 20.0)) -> UtacvAssessment:
    """Compare a one-sided acceleration PSD in g²/Hz with a comfort curve (docs/reference.md §4).

    Only the PSD's own bins with ``band[0] <= f <= band[1]`` are compared (no
    interpolation of the PSD), so ``met_up_to_hz`` is resolved to the PSD grid:
    it is the last passing bin before the first failing one. The default band
    0.5–20 Hz covers the 1–20 Hz range where whole-body vibration matters
    (paper §3, before eq. 16) and starts at the lowest frequency a 4 s Welch segment resolves.

    Parameters
    ----------
    psd_g2 : Psd
        PSD with ``units == UNITS_G2`` and ``psd`` of shape (F,); convert with
        :func:`to_g2_per_hz` first.
    curve : ComfortCurve, optional
        Default :func:`hyperloop_env.metrics.criteria.utacv_curve`.
    band : (float, float)
        Frequency band [Hz], inside the curve's tabulated range.
    """
    if psd_g2.units != UNITS_G2:
        raise ValueError(f"utacv_assessment: PSD must be in {UNITS_G2!r}, got {psd_g2.units!r} "
                         "(use to_g2_per_hz)")
    if psd_g2.psd.ndim != 1:
        raise ValueError(f"utacv_assessment: assess one PSD at a time, got psd shape {psd_g2.psd.shape}")
    lo, hi = float(band[0]), float(band[1])
    if not (0 < lo < hi):
        raise ValueError(f"utacv_assessment: band must satisfy 0 < low < high, got {band}")
    curve = utacv_curve() if curve is None else curve
    f = psd_g2.frequencies_hz
    keep = (f >= lo) & (f <= hi)
    if not np.any(keep):
        raise ValueError(f"utacv_assessment: no PSD bin inside band {band} (resolution {psd_g2.resolution_hz:g} Hz)")
    fb = f[keep]
    ratio = psd_g2.psd[keep] / curve.limit(fb)
    i_worst = int(np.argmax(ratio))
    fails = np.flatnonzero(ratio > 1.0)
    if fails.size == 0:
        met_up_to = hi
    elif fails[0] == 0:
        met_up_to = math.nan
    else:
        met_up_to = float(fb[fails[0] - 1])
    return UtacvAssessment(float(ratio[i_worst]), float(fb[i_worst]), met_up_to, (lo, hi), curve.name)


def track_displacement_psd_hz(f_hz, roughness_A_m: float = 1e-6, speed_m_s: float = 150.0, form: str = "eq17") -> np.ndarray:
    """Temporal one-sided track displacement PSD per Hz [m²/Hz] at speed V.

    ``G(f) = 2π Φ(2πf/V) / V`` with Φ the spatial PSD per rad/m from
    :func:`hyperloop_env.model.track.roughness_psd`. For the default ``form="eq17"``,
    ``Φ = A/Ω²`` and ``G(f) = A V / (2π f²)``; ``form="eq16"`` reads the paper's
    eq. 16 literally (docs/reference.md §3.2).

    Parameters
    ----------
    f_hz : array_like
        Frequencies [Hz], all > 0 (the spectrum diverges at 0).
    roughness_A_m : float
        Roughness amplitude A.
    speed_m_s : float
        Vehicle speed V [m/s], > 0.

    Returns
    -------
    ndarray, shape of ``f_hz``
    """
    f = np.asarray(f_hz, dtype=np.float64)
    if np.any(~(f > 0)):
        raise ValueError("track_displacement_psd_hz: frequencies must be > 0 Hz (the roughness PSD diverges at 0)")
    if not (speed_m_s > 0):
        raise ValueError(f"track_displacement_psd_hz: speed_m_s must be > 0, got {speed_m_s}")
    omega_spatial = 2.0 * np.pi * f / speed_m_s  # rad/m
    return 2.0 * np.pi * roughness_psd(omega_spatial, roughness_A_m, speed_m_s, form) / speed_m_s


def analytic_acceleration_psd(sys, f_hz, input_psd_per_hz, output: int = 0, input: int = 0) -> np.ndarray:
    """Output PSD ``|H(j2πf)|² · S_in(f)`` of an LTI system driven by a stationary input.

    With ``sys`` from track displacement [m] to body acceleration [m/s²] and
    ``input_psd_per_hz`` from :func:`track_displacement_psd_hz`, this is the
    dimensionally consistent eq. 17, in (m/s²)²/Hz (:func:`to_g2_per_hz` for g²/Hz).

    Parameters
    ----------
    sys : control.LTI
        Continuous- or discrete-time python-control system (TransferFunction or
        StateSpace). For MIMO systems ``output`` and ``input`` select the channel.
    f_hz : array_like, shape (F,)
        Frequencies [Hz], any order (kept as given).
    input_psd_per_hz : float or array_like, shape (F,)
        One-sided input PSD per Hz.

    Returns
    -------
    ndarray, shape (F,)
    """
    f = np.atleast_1d(np.asarray(f_hz, dtype=np.float64))
    w = 2.0 * np.pi * f
    # Evaluate sys directly: control.frequency_response sorts omega, which would
    # misalign the result with an unsorted input PSD.
    if sys.isdtime(strict=True):
        if np.any(w * sys.dt > np.pi):
            raise ValueError(f"analytic_acceleration_psd: frequencies above Nyquist {0.5 / sys.dt:g} Hz")
        z = np.exp(1j * w * sys.dt)
    else:
        z = 1j * w
    h = np.asarray(sys(z, squeeze=False))[output, input]
    return np.abs(h) ** 2 * np.asarray(input_psd_per_hz, dtype=np.float64)
