"""Track profiles: guideway elevation against position along the track.

A profile is defined in space, not time, so the rear corner sees what the front
corner saw L/V earlier and a change of speed shifts the frequency content.

A :class:`TrackProfile` is a sampled grid (linear interpolation; for random
roughness and band-limited noise) plus up to a few analytic features (step,
half-sine bump, sines) evaluated exactly. Both parts are plain arrays so the
compiled physics kernels can evaluate them (:func:`track_elevation_at`); the
same function serves Python callers, tests and plots, so there is one copy of
the track law.

Track roughness (paper eq. 16/17, docs/reference.md §3.2)
----------------------------------------------------
Eq. 17 (``Φ = A V |jω G_s|² 2π``) follows from a one-sided track displacement PSD
``S(ω) = A V / ω²`` [m²/(rad/s)], i.e. the classical guideway model
``Φ(Ω) = A / Ω²`` [m²/(rad/m)] in space (Ω in rad/m) seen at speed V. That is the
default (``form="eq17"``). ``form="eq16"`` takes eq. 16 literally,
``S(ω) = A V / ω``, i.e. ``Φ(Ω) = A V / Ω`` in space (speed dependent, and A then
carries units of m²/s per rad/s·s; kept only for comparison with the paper's text).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from hyperloop_env.model import kernel_cache

kernel_cache.check()  # before any kernel runs: drop cache entries compiled from older sources

__all__ = [
    "TrackProfile",
    "track_elevation_at",
    "flat",
    "step",
    "bump",
    "sines",
    "white_noise",
    "roughness",
    "roughness_psd",
    "FEATURE_STEP",
    "FEATURE_BUMP",
    "FEATURE_SINE",
]

FEATURE_NONE = 0
FEATURE_STEP = 1  # [kind, amplitude_m, start_m, unused]
FEATURE_BUMP = 2  # [kind, amplitude_m, start_m, length_m]   half-sine
FEATURE_SINE = 3  # [kind, amplitude_m, wavelength_m, phase_rad]
MAX_FEATURES = 4


@numba.njit(cache=True, inline="always")
def grid_elevation_at(x, grid, x0, dx, feats):
    """Elevation [m] at ``x`` from the grid alone (linear interpolation; ends hold); ``feats`` unused."""
    n = grid.shape[0]
    u = (x - x0) / dx
    if u <= 0.0:
        return np.float64(grid[0])
    if u >= n - 1:
        return np.float64(grid[n - 1])
    i = int(u)
    w = u - i
    return grid[i] * (1.0 - w) + grid[i + 1] * w


@numba.njit(cache=True, fastmath=False)
def track_elevation_at(x, grid, x0, dx, feats):
    """Elevation [m] at position ``x`` [m] of one profile (grid + analytic features).

    Beyond the grid the end values hold. Compiled: used inside the physics kernels.
    """
    z = grid_elevation_at(x, grid, x0, dx, feats)
    # feats: the (K, 4) feature rows, flattened (row k at 4k)
    for k in range(feats.shape[0] // 4):
        f = 4 * k
        kind = feats[f]
        if kind == FEATURE_NONE:  # TrackProfile keeps the active rows first
            break
        if kind == FEATURE_STEP:
            if x >= feats[f + 2]:
                z += feats[f + 1]
        elif kind == FEATURE_BUMP:
            s = x - feats[f + 2]
            if s > 0.0 and s < feats[f + 3]:
                z += feats[f + 1] * math.sin(math.pi * s / feats[f + 3])
        elif kind == FEATURE_SINE:
            z += feats[f + 1] * math.sin(2.0 * math.pi * x / feats[f + 2] + feats[f + 3])
    return z


@numba.njit(cache=True)
def _elevation_many(xs, grid, x0, dx, feats, out):
    for i in range(xs.shape[0]):
        out[i] = track_elevation_at(xs[i], grid, x0, dx, feats)


@dataclass(frozen=True, eq=False)
class TrackProfile:
    """Guideway elevation z_t(x): a sampled grid plus analytic features.

    Attributes
    ----------
    grid : ndarray, shape (N,)
        Elevation samples [m] at ``x0_m + i * dx_m`` (linear interpolation; ends hold).
    x0_m, dx_m : float
        Position of the first sample and the spacing [m].
    features : ndarray, shape (K, 4)
        Analytic features, rows ``[kind, amplitude_m, a, b]`` (see module constants).
    name : str
        Label for plots and reports.
    """

    grid: np.ndarray
    x0_m: float
    dx_m: float
    features: np.ndarray
    name: str = "track"

    def __post_init__(self):
        grid = np.ascontiguousarray(self.grid, dtype=np.float64)
        feats = np.ascontiguousarray(self.features, dtype=np.float64).reshape(-1, 4)
        if grid.ndim != 1 or grid.size < 2:
            raise ValueError(f"TrackProfile.grid must be 1-D with at least 2 samples, got shape {grid.shape}")
        if not np.all(np.isfinite(grid)) or not np.all(np.isfinite(feats)):
            raise ValueError("TrackProfile: grid and features must be finite (no NaN or inf)")
        if not (self.dx_m > 0 and math.isfinite(self.dx_m)):
            raise ValueError(f"TrackProfile.dx_m must be > 0, got {self.dx_m!r}")
        if feats.shape[0] > MAX_FEATURES:
            raise ValueError(f"TrackProfile: at most {MAX_FEATURES} analytic features, got {feats.shape[0]}")
        for row in feats:
            if row[0] not in (FEATURE_NONE, FEATURE_STEP, FEATURE_BUMP, FEATURE_SINE):
                raise ValueError(f"TrackProfile: unknown feature kind {row[0]!r} (0 none, 1 step, 2 bump, 3 sine)")
            if row[0] == FEATURE_BUMP and row[3] <= 0:
                raise ValueError(f"TrackProfile: bump length must be > 0, got {row[3]}")
            if row[0] == FEATURE_SINE and row[2] <= 0:
                raise ValueError(f"TrackProfile: sine wavelength must be > 0, got {row[2]}")
        # active features first: the compiled lookup stops at the first empty row
        feats = feats[feats[:, 0] != FEATURE_NONE]
        padded = np.zeros((MAX_FEATURES, 4))
        padded[: feats.shape[0]] = feats
        object.__setattr__(self, "grid", grid)
        object.__setattr__(self, "features", padded)

    def elevation(self, x_m) -> np.ndarray:
        """Elevation [m] at positions ``x_m`` (any shape)."""
        xs = np.asarray(x_m, dtype=np.float64)
        flat_x = np.ascontiguousarray(xs.reshape(-1))
        out = np.empty_like(flat_x)
        _elevation_many(flat_x, self.grid, float(self.x0_m), float(self.dx_m), self.features.ravel(), out)
        return out.reshape(xs.shape)

    def __add__(self, other: "TrackProfile") -> "TrackProfile":
        """Superpose two profiles (grids must match unless one of them is flat)."""
        a_flat = not np.any(self.grid)
        b_flat = not np.any(other.grid)
        if a_flat:
            grid, x0, dx = other.grid, other.x0_m, other.dx_m
        elif b_flat:
            grid, x0, dx = self.grid, self.x0_m, self.dx_m
        elif self.grid.size == other.grid.size and self.x0_m == other.x0_m and self.dx_m == other.dx_m:
            grid, x0, dx = self.grid + other.grid, self.x0_m, self.dx_m
        else:
            raise ValueError("TrackProfile: cannot add two sampled profiles on different grids")
        feats = np.vstack([f[f[:, 0] != FEATURE_NONE] for f in (self.features, other.features)])
        return TrackProfile(grid, x0, dx, feats, name=f"{self.name}+{other.name}")


def flat(name: str = "flat") -> TrackProfile:
    return TrackProfile(np.zeros(2), 0.0, 1.0, np.zeros((0, 4)), name=name)


def step(amplitude_m: float = 1e-3, start_m: float = 0.0) -> TrackProfile:
    """Elevation step of ``amplitude_m`` at ``start_m``."""
    return TrackProfile(np.zeros(2), 0.0, 1.0, [[FEATURE_STEP, amplitude_m, start_m, 0.0]], name="step")


def bump(amplitude_m: float = 5e-3, length_m: float = 15.0, start_m: float = 15.0) -> TrackProfile:
    """Half-sine bump ``A sin(π s / ℓ)`` for ``0 < s < ℓ`` (paper section 4: 5 mm).

    The paper gives no length; the default 15 m lasts 0.1 s at 150 m/s (a 5 Hz
    half-wave, between the body mode at 3.1 Hz and the upper comfort band).
    """
    if length_m <= 0:
        raise ValueError(f"bump: length_m must be > 0, got {length_m}")
    return TrackProfile(np.zeros(2), 0.0, 1.0, [[FEATURE_BUMP, amplitude_m, start_m, length_m]], name="bump")


def sines(amplitudes_m, frequencies_hz, speed_m_s: float = 150.0, phases_rad=None) -> TrackProfile:
    """Sum of sines, each given by its temporal frequency at ``speed_m_s``.

    The paper's combined case is ``sines([2e-3, 1e-3], [0.05, 9.0])`` at 150 m/s.
    The profile is stored by wavelength ``V/f``, so at another speed the
    frequencies scale with speed.
    """
    amps = np.atleast_1d(np.asarray(amplitudes_m, dtype=float))
    freqs = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    phases = np.zeros_like(amps) if phases_rad is None else np.atleast_1d(np.asarray(phases_rad, dtype=float))
    if not (amps.shape == freqs.shape == phases.shape):
        raise ValueError("sines: amplitudes_m, frequencies_hz and phases_rad must have the same length")
    if np.any(freqs <= 0):
        raise ValueError(f"sines: frequencies must be > 0 Hz, got {freqs}")
    feats = [[FEATURE_SINE, a, speed_m_s / f, p] for a, f, p in zip(amps, freqs, phases)]
    return TrackProfile(np.zeros(2), 0.0, 1.0, feats, name="sines")


def _grid(length_m: float, dx_m: float, x0_m: float):
    if not (length_m > 0 and dx_m > 0):
        raise ValueError(f"track length_m and dx_m must be > 0, got {length_m}, {dx_m}")
    n = int(math.ceil(length_m / dx_m)) + 1
    n += n % 2  # even length for the real FFT
    return n, x0_m + dx_m * np.arange(n)


def _taper(x, x0_m, taper_m):
    if taper_m <= 0:
        return 1.0
    s = np.clip((x - x0_m) / taper_m, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * s)


def roughness_psd(omega_rad_per_m, roughness_A_m: float = 1e-6, speed_m_s: float = 150.0, form: str = "eq17"):
    """One-sided spatial displacement PSD Φ(Ω) [m²/(rad/m)] of the guideway roughness.

    ``form="eq17"``: ``A/Ω²`` (dimensionally consistent with eq. 17; default).
    ``form="eq16"``: ``A V/Ω`` (eq. 16 read literally).
    The temporal one-sided PSD at speed V is ``S(ω) = Φ(ω/V)/V`` per rad/s, or
    ``G(f) = 2π S(2πf)`` per Hz.
    """
    omega = np.asarray(omega_rad_per_m, dtype=float)
    with np.errstate(divide="ignore"):
        if form == "eq17":
            return roughness_A_m / omega**2
        if form == "eq16":
            return roughness_A_m * speed_m_s / omega
    raise ValueError(f"roughness_psd: form must be 'eq17' or 'eq16', got {form!r}")


def _spectral_synthesis(rng, n, dx_m, psd_of_omega):
    """Gaussian profile with one-sided PSD ``psd_of_omega`` on an n-point grid (FFT method)."""
    k = np.arange(n // 2 + 1)
    d_omega = 2.0 * np.pi / (n * dx_m)
    omega = k * d_omega
    psd = np.zeros_like(omega)
    psd[1:] = psd_of_omega(omega[1:])
    psd[~np.isfinite(psd)] = 0.0
    return _synthesise(rng, n, np.sqrt(psd * d_omega))


def _synthesise(rng, n, amp):
    """``x_n = Σ a_k cos(Ω_k x + φ_k)``, ``E[a_k²] = 2 Φ_k ΔΩ``; ``amp = sqrt(Φ_k ΔΩ)`` (complex Gaussian coefficients)."""
    coef = (rng.standard_normal(amp.size) + 1j * rng.standard_normal(amp.size)) * amp
    coef *= n / 2.0
    coef[0] = 0.0
    coef[-1] = coef[-1].real
    return np.fft.irfft(coef, n=n)


def _roughness_band_variance(lo, hi, roughness_A_m: float, speed_m_s: float, form: str):
    """``∫ Φ(Ω) dΩ`` from ``lo`` to ``hi`` [rad/m] (arrays allowed): the variance [m²] of the
    roughness in that band, exactly (the closed forms of :func:`roughness_psd`)."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    if form == "eq17":
        return roughness_A_m * (1.0 / lo - 1.0 / hi)
    if form == "eq16":
        return roughness_A_m * speed_m_s * np.log(hi / lo)
    raise ValueError(f"roughness_psd: form must be 'eq17' or 'eq16', got {form!r}")


#: the roughness is synthesised on an FFT period of at least this many longest wavelengths
#: (``max_wavelength_m``), so that the steep long-wave end of the spectrum gets >= 6 lines per octave
ROUGHNESS_FFT_WAVELENGTHS = 6.0
#: ... but on no more than 2**22 points beyond the track's own grid (a very long max_wavelength_m)
_ROUGHNESS_FFT_MAX = 2**22


def _roughness_fft_length(n: int, dx_m: float, max_wavelength_m: float) -> int:
    """FFT length for an n-sample track: n itself when the track is already >= 6 longest waves long,
    else the next power of two >= 6 ``max_wavelength_m`` / ``dx_m`` (the track is its first n samples)."""
    need = ROUGHNESS_FFT_WAVELENGTHS * max_wavelength_m / dx_m
    if n >= need:
        return n
    return max(n, min(1 << int(math.ceil(math.log2(need))), _ROUGHNESS_FFT_MAX))


class _RoughnessPlan(NamedTuple):
    n: int  # track samples
    n_fft: int  # synthesis length (>= n): the track is its first n samples
    k_first: int  # FFT index of the first line in the band
    coef_scale: np.ndarray  # per line: sqrt(line variance) * n_fft / 2 (x2 on a Nyquist line, which irfft reads real)
    line_omega: np.ndarray  # the lines' wavenumbers [rad/m]
    line_var: np.ndarray  # the lines' variances [m²]: ∫ Φ over each line's cell; they sum to ∫ Φ over the band
    taper: np.ndarray  # fade-in (n,)


@functools.lru_cache(maxsize=32)
def _roughness_plan(length_m, roughness_A_m, speed_m_s, form, dx_m, min_wavelength_m, max_wavelength_m, taper_m, x0_m):
    """The deterministic part of :func:`roughness` (line variances, taper), computed once per setting:
    an env draws a new profile at every reset, and this part was half of a reset's cost.

    Lines ``Ω_k = k ΔΩ``, ``ΔΩ = 2π/(n_fft dx)``, for the k with ``Ω_k`` in the band [lo, hi]. Line k
    stands for the cell ``[Ω_k − ΔΩ/2, Ω_k + ΔΩ/2]`` clipped to the band (the first cell starts at lo,
    the last ends at hi), and its variance is the PSD's integral over that cell, not ``Φ(Ω_k) ΔΩ``: the
    midpoint value overstates a steep spectrum's cell next to the cut-off (+22 % in the 0.5-1 Hz octave
    of a 5 s track at 150 m/s, +13 % total for A/Ω²). The cells tile the band, so the line variances add
    up to the band's variance exactly.
    """
    n, x = _grid(length_m, dx_m, x0_m)
    n_fft = _roughness_fft_length(n, dx_m, max_wavelength_m)
    lo, hi = 2 * np.pi / max_wavelength_m, 2 * np.pi / min_wavelength_m
    d_omega = 2.0 * np.pi / (n_fft * dx_m)
    k1 = max(1, math.ceil(lo / d_omega * (1.0 - 1e-12)))  # lines at the cut-offs themselves count as inside
    k2 = min(n_fft // 2, math.floor(hi / d_omega * (1.0 + 1e-12)))
    k = np.arange(k1, max(k2, k1 - 1) + 1)
    omega = k * d_omega
    edges = np.clip((np.arange(k1, k1 + k.size + 1) - 0.5) * d_omega, lo, hi)
    if k.size:
        edges[0], edges[-1] = lo, hi
        line_var = _roughness_band_variance(edges[:-1], edges[1:], roughness_A_m, speed_m_s, form)
    else:
        roughness_psd(1.0, roughness_A_m, speed_m_s, form)  # validates form
        line_var = np.zeros(0)
    coef_scale = np.sqrt(line_var) * (n_fft / 2.0)
    if k.size and k[-1] == n_fft // 2:
        coef_scale[-1] *= 2.0  # the Nyquist line: irfft keeps only the real part and counts it once
    taper = _taper(x, max(x0_m, 0.0) if taper_m > 0 else x0_m, taper_m) * np.ones(n)
    if taper_m > 0:
        taper[x < 0.0] = 0.0
    for a in (coef_scale, omega, line_var, taper):
        a.flags.writeable = False
    return _RoughnessPlan(n, n_fft, k1, coef_scale, omega, line_var, taper)


def roughness(
    rng: np.random.Generator,
    length_m: float,
    roughness_A_m: float = 1e-6,
    speed_m_s: float = 150.0,
    form: str = "eq17",
    dx_m: float = 0.25,
    min_wavelength_m: float = 1.0,
    max_wavelength_m: float = 300.0,
    taper_m: float = 20.0,
    x0_m: float = -5.0,
) -> TrackProfile:
    """Random guideway roughness with the PSD of :func:`roughness_psd`.

    The spectrum is kept between ``max_wavelength_m`` (default 300 m: 0.5 Hz at
    150 m/s; longer waves are followed quasi-statically and make the 1/Ω² variance
    diverge) and ``min_wavelength_m`` (1 m: 150 Hz at 150 m/s, above the comfort band
    and well inside the grid's Nyquist 1/(2 dx)). The first ``taper_m`` metres fade
    in with a half-cosine so a pod starting at rest at x = 0 sees no jump.

    Spectral synthesis with exact-variance lines: a sum of cosines with random phases on an
    FFT period of at least 6 ``max_wavelength_m`` (a short track is the first stretch of a
    longer periodic profile), each line carrying the PSD's integral over its frequency cell;
    see ``_roughness_plan`` and docs/model.md ("roughness band").
    """
    if min_wavelength_m < 2 * dx_m:
        raise ValueError(f"roughness: min_wavelength_m ({min_wavelength_m}) must be >= 2*dx_m ({2 * dx_m})")
    if roughness_A_m < 0:
        raise ValueError(f"roughness: roughness_A_m must be >= 0, got {roughness_A_m}")
    plan = _roughness_plan(float(length_m), float(roughness_A_m), float(speed_m_s), form, float(dx_m),
                           float(min_wavelength_m), float(max_wavelength_m), float(taper_m), float(x0_m))
    m = plan.coef_scale.size
    coef = np.zeros(plan.k_first + m, dtype=np.complex128)  # irfft pads the lines above the band with zeros
    coef[plan.k_first:] = rng.standard_normal(2 * m).view(np.complex128) * plan.coef_scale
    z = np.fft.irfft(coef, n=plan.n_fft)[: plan.n] * plan.taper
    return TrackProfile(z, x0_m, dx_m, np.zeros((0, 4)), name="roughness")


def white_noise(
    rng: np.random.Generator,
    length_m: float,
    peak_m: float = 1e-3,
    bandwidth_hz: float = 50.0,
    speed_m_s: float = 150.0,
    dx_m: float = 0.25,
    taper_m: float = 5.0,
    x0_m: float = -5.0,
) -> TrackProfile:
    """Band-limited white-noise roughness scaled so that ``max |z| = peak_m``.

    Flat spatial spectrum up to the wavenumber of ``bandwidth_hz`` at ``speed_m_s``
    (default 50 Hz at 150 m/s: a 3 m wavelength); the paper's case is a 1 mm peak.
    """
    if bandwidth_hz <= 0 or peak_m < 0:
        raise ValueError(f"white_noise: bandwidth_hz must be > 0 and peak_m >= 0, got {bandwidth_hz}, {peak_m}")
    n, x = _grid(length_m, dx_m, x0_m)
    hi = 2 * np.pi * bandwidth_hz / speed_m_s
    if hi > np.pi / dx_m:
        raise ValueError(f"white_noise: bandwidth {bandwidth_hz} Hz exceeds the grid's Nyquist at {speed_m_s} m/s")
    z = _spectral_synthesis(rng, n, dx_m, lambda om: (om <= hi).astype(float))
    z *= _taper(x, 0.0, taper_m)
    z[x < 0.0] = 0.0
    peak = np.max(np.abs(z))
    if peak > 0:
        z *= peak_m / peak
    return TrackProfile(z, x0_m, dx_m, np.zeros((0, 4)), name="white_noise")
