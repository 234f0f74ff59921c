"""The report's structure and what every section shares: configuration, the paper's values, simulation.

:class:`ReproConfig` (everything the reproduction depends on), the report's pieces
(:class:`Row`, :class:`FigureSpec`, :class:`Section`), :data:`PAPER` (the values the
paper prints), small formatting helpers, and the direct runs of the compiled kernels
(:func:`simulate_quarter`, :func:`simulate_pod`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from hyperloop_env.model import physics, stepping, track
from hyperloop_env.model.params import ActuatorParams, QuarterParams, VehicleParams

#: The paper's printed values (section 2.3, Table 2, section 4); None where it prints none.
PAPER: dict[str, Any] = {
    "passive_poles": [[-3.54, 19.2], [-3.54, -19.2], [-23.6, 0.0], [-1015.4, 0.0]],
    "passive_damping_ratio": 0.182,
    "Gp_zeros": [[-19.0, 15.9], [-19.0, -15.9]],
    "Gs_zeros": [[-16.1, 0.0]],
    "k_m_star_N_per_m": 7.405e5,
    "pod_bump_peak_pitch_deg_below": 0.04,
    # controlled results (section 3.2, Fig. 14-16, section 4, Fig. 20, section 5)
    "controlled_step_lead_pd": "overdamped (no overshoot)",
    "controlled_uncertainty": "no negative influence on the control performance",
    "utacv_met_up_to_hz": {"lead": 4.0, "lead_pd": 4.0},
    "pitch_peak_deg_below": {"passive": 0.04, "lead": 0.01, "lead_pd": 0.01},
    "pitch_settles_after_s": 0.2,
}


# ---------------------------------------------------------------------------
# Configuration and report structure


@dataclass(frozen=True)
class ReproConfig:
    """Everything the reproduction depends on; the defaults are the paper's case."""

    quarter: QuarterParams = field(default_factory=QuarterParams)
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    actuators: ActuatorParams = field(default_factory=ActuatorParams)
    speed_m_s: float = 150.0
    """V of section 4."""
    control_dt_s: float = 0.005
    substeps: int = 4
    bump_amplitude_m: float = 5e-3
    """Section 4: 5 mm half-sine bump."""
    bump_length_m: float = 15.0
    """Our choice (the paper gives none): 0.1 s at 150 m/s."""
    bump_start_m: float = 15.0
    bump_duration_s: float = 1.5
    step_duration_s: float = 2.0
    step_dt_s: float = 1e-3
    uncertainty_spread: float = 0.2
    """Section 2.3: ±20 % on m_p, m_s and Λ_L."""
    controlled_step_window_s: float = 10.0
    """Window of the controlled step metrics (the lead's zero at 0.0095 rad/s leaves a slow tail)."""
    controlled_plot_s: float = 3.0
    roughness_A_m: float = 1e-6
    """Fig. 16: roughness amplitude A of the track PSD (eq. 17 form)."""
    psd_resolution_hz: float = 0.01
    """Frequency grid of the analytic PSD (and so the resolution of ``utacv_met_up_to_hz``)."""
    psd_env_check_s: float = 20.0
    """Fig. 16 cross-check: one roughness episode of the linear env per controller (the first 2 s skipped)."""
    utacv_band_hz: tuple = (0.5, 20.0)
    white_noise_duration_s: float = 5.0
    """Fig. 18: our choice (the paper gives none)."""
    white_noise_seed: int = 0
    pod_bump_controlled_duration_s: float = 3.0
    """Fig. 20 with control: long enough for the lead's pitch to peak (about 2 s)."""
    combined_duration_s: float = 25.0
    """Fig. 21: 5 s of start-up transient, then one period of the 0.05 Hz sine."""
    combined_skip_s: float = 5.0

    @property
    def bump(self) -> track.TrackProfile:
        return track.bump(self.bump_amplitude_m, self.bump_length_m, self.bump_start_m)


@dataclass(frozen=True)
class Row:
    """One line of the README table."""

    quantity: str
    paper: str
    reproduced: str
    note: str = ""


@dataclass(frozen=True)
class FigureSpec:
    filename: str
    caption: str
    plot: Callable[[dict, Any], None]
    size_in: tuple[float, float] = (10.0, 4.2)


@dataclass(frozen=True)
class Section:
    name: str
    compute: Callable[[ReproConfig], dict]
    summary: Callable[[dict], dict]
    rows: Callable[[dict], list]
    figures: tuple = ()


# ---------------------------------------------------------------------------
# Small helpers


def complex_pairs(values) -> list[list[float]]:
    """Complex numbers as [re, im], sorted by real part then imaginary part, both descending."""
    out = [[float(np.real(v)), float(np.imag(v))] for v in np.atleast_1d(values)]
    return sorted(out, key=lambda p: (-p[0], -p[1]))


def format_complex_pairs(pairs, digits) -> str:
    """[[-3.54, 19.2], [-3.54, -19.2], [-23.6, 0]] -> '-3.54 ± 19.2j, -23.6'."""
    parts, seen = [], set()
    for re, im in pairs:
        if im < 0 and (re, -im) in seen:
            continue
        seen.add((re, im))
        parts.append(f"{re:.{digits}f} ± {abs(im):.{digits}f}j" if im != 0 else f"{re:.{digits}f}")
    return ", ".join(parts)


def settling_time(t, y, final=1.0, band=0.02) -> float:
    """Last time |y - final| leaves the ±band·final tube."""
    outside = np.nonzero(np.abs(y - final) > band * abs(final))[0]
    if outside.size == 0:
        return float(t[0])
    if outside[-1] + 1 >= t.size:
        return math.inf  # not settled within the window
    return float(t[outside[-1] + 1])


# ---------------------------------------------------------------------------
# Simulation (compiled fixed-step kernels)


def simulate_quarter(params_row, trk, duration_s, dt_s=0.005, substeps=4, speed_m_s=150.0, policy=None) -> dict:
    """Run one quarter suspension; returns the signal histories by name (``CORNER_SIGNALS``).

    ``policy(t, signals) -> action (2,)`` is called before each step (None: zero action).
    """
    n = int(round(duration_s / dt_s))
    states = np.zeros((1, 5))
    pos = np.zeros(1)
    sig_hist = np.empty((n, physics.n_signals(1)))
    sig = np.zeros(physics.n_signals(1))
    action = np.zeros((1, 2))
    for k in range(n):
        if policy is not None:
            action[0] = policy(k * dt_s, sig)
        states, pos, s = stepping.quarter_step(states, pos, speed_m_s, action, params_row, trk, dt_s, substeps)
        sig = s[0]
        sig_hist[k] = sig
    out = {name: sig_hist[:, i] for i, name in enumerate(physics.CORNER_SIGNALS)}
    out["position_m"] = sig_hist[:, physics.N_CSIG + 3]
    out["t_s"] = dt_s * np.arange(1, n + 1)
    return out


def simulate_pod(params_row, trk, duration_s, dt_s=0.005, substeps=4, speed_m_s=150.0, policy=None) -> dict:
    """Run one 3-DOF pod at constant reference speed; returns signal histories by name.

    Corner signals get a ``front_`` / ``rear_`` prefix; vehicle signals keep their names.
    """
    n = int(round(duration_s / dt_s))
    states = np.zeros((1, 12))
    states[0, 1] = speed_m_s
    nsig = physics.n_signals(2)
    sig_hist = np.empty((n, nsig))
    sig = np.zeros(nsig)
    action = np.zeros((1, 4))
    for k in range(n):
        if policy is not None:
            action[0] = policy(k * dt_s, sig)
        states, s = stepping.pod_step(states, speed_m_s, 0.0, action, params_row, trk, dt_s, substeps)
        sig = s[0]
        sig_hist[k] = sig
    out = {}
    for c, prefix in enumerate(("front_", "rear_")):
        for i, name in enumerate(physics.CORNER_SIGNALS):
            out[prefix + name] = sig_hist[:, c * physics.N_CSIG + i]
    for i, name in enumerate(physics.VEHICLE_SIGNALS):
        out[name] = sig_hist[:, 2 * physics.N_CSIG + i]
    out["t_s"] = dt_s * np.arange(1, n + 1)
    return out
