"""The lead compensator (paper section 3.1) and the lead plus PD (section 3.2).

Re-exported by :mod:`baselines.controllers` (see there for the registry and ``make_controller``).
"""

from __future__ import annotations

import control
import numpy as np

from . import design
from .base import DEFAULT_LEAK_RAD_S, EnvSpec, LinearController, check_method, check_positive, measurement_matrix

__all__ = ["LeadController", "LeadPDController"]


class LeadController(LinearController):
    """Lead compensator on the primary actuator (paper section 3.1, eq. 18–20, Table 3).

    ``F_a = −K_lead(s) · y``, ``K_lead = K_c (s + a_lead)/(s + b_lead)``, K_c = 1.887e6 N/m,
    a_lead = 0.0095 rad/s, b_lead = 24.1 rad/s, discretised with Tustin
    (``control.c2d(..., "tustin")``) at the env's control step. The damper stays
    passive (u_d = 0). The sign: a primary above equilibrium is pushed down, so the
    compensator adds ``K_lead`` to the primary's stiffness, as in eq. 18
    (``Z_p = k_m*/(m_p s² + K(s) + k_m*) Z_t + …``).

    Measured signal ``y`` (option ``measurement``):

    * ``"z_p"`` (default with ``observe="state"``): the primary displacement, as the paper.
    * ``"gap"`` (default and only choice with ``observe="sensors"``): the air-gap
      deviation ``h − h0 = z_p − z_t``, which is what an Inductrack pod measures; the
      absolute z_p is not observable from the sensors (only through a double
      integration of the primary accelerometer). ``y = z_p − z_t`` has the same
      loop from F_a to y as z_p (z_t is an exogenous input), hence the same
      closed-loop eigenvalues; but the track now enters through the compensator, the
      feedback stiffens the magnet–track coupling instead of isolating the primary
      from the track, and the response to the track differs.

    At 200 Hz the sampled loop is stable in both actuator modes, though the paper's
    gains leave a lightly damped body mode (|z| = 0.9961 at 2.40 Hz ideal, 0.9952 at
    2.38 Hz physical; the passive body mode has ζ = 0.18, this one ζ ≈ 0.05): see
    :meth:`closed_loop_eigenvalues`. On ``roughness`` (HyperloopPod-v0, ideal, 16
    seeds) the paper's z_p feedback is worse than passive (Wk r.m.s. 3.04 against
    2.21 m/s²) and hits the 40 mm travel limit in 6 of 16 episodes; the gap feedback
    is better than passive (1.89).
    """

    name = "lead"
    OPTION_NAMES = ("lead_gain_N_per_m", "lead_zero_rad_s", "lead_pole_rad_s", "measurement", "discretisation")

    def __init__(self, spec: EnvSpec, lead_gain_N_per_m=design.LEAD_GAIN_N_PER_M,
                 lead_zero_rad_s=design.LEAD_ZERO_RAD_S, lead_pole_rad_s=design.LEAD_POLE_RAD_S,
                 measurement=None, discretisation="tustin", **pd):
        cls = type(self).__name__
        kc = check_positive(cls, "lead_gain_N_per_m", lead_gain_N_per_m)
        a = check_positive(cls, "lead_zero_rad_s", lead_zero_rad_s, allow_zero=True)
        b = check_positive(cls, "lead_pole_rad_s", lead_pole_rad_s)
        if measurement is None:
            measurement = "z_p" if spec.observe == "state" else "gap"
        if measurement not in ("z_p", "gap"):
            raise ValueError(f"{cls}: measurement must be 'z_p' or 'gap', got {measurement!r}")
        if measurement == "z_p" and spec.observe != "state":
            raise ValueError(f"{cls}: measurement='z_p' needs observe='state' (the sensors measure the air gap "
                             f"h − h0 = z_p − z_t, not z_p); use measurement='gap'")
        check_method(cls, "discretisation", discretisation)
        self.lead = design.lead_tf(kc, a, b)
        self.options = dict(lead_gain_N_per_m=kc, lead_zero_rad_s=a, lead_pole_rad_s=b, measurement=measurement,
                            discretisation=discretisation)
        dt = spec.control_dt_s
        if spec.observe == "state":
            block = design.STATE_BLOCK
            y = [(1.0, "z_p")] if measurement == "z_p" else [(1.0, "z_p"), (-1.0, "z_t")]
        else:
            block = design.SENSOR_BLOCK
            y = [(1.0, "air_gap_deviation")]
        rows = [y]
        names = [measurement]
        damper = self._damper_filter(spec, pd, rows, names, discretisation)
        lead_d = design.discretise(-self.lead, dt, discretisation)
        if damper is None:
            # outputs [F_cmd, u_d = 0] from the one measurement
            sysd = control.ss(lead_d.A, lead_d.B, np.vstack([lead_d.C, np.zeros_like(lead_d.C)]),
                              np.vstack([lead_d.D, np.zeros_like(lead_d.D)]), dt)
        else:
            sysd = control.append(lead_d, damper)
        super().__init__(spec, measurement_matrix(block, rows), sysd, tuple(names))

    def _damper_filter(self, spec, pd, rows, names, discretisation):
        """The u_d filter (None: passive damper); appends its measurement to ``rows``/``names``."""
        if pd:
            raise ValueError(f"{self.name}: unknown option(s) {sorted(pd)}")
        return None


class LeadPDController(LeadController):
    """The lead on the primary plus the PD of Table 4 on the secondary damper (paper section 3.2).

    ``u_d = C(s) · z_s``, ``C(s) = K_P + K_D s/(T_f s + 1)``, K_P = 510 N/m,
    K_D = 7e5 N s/m, T_f = 0.004 s, Tustin at the env's control step; the lead is
    :class:`LeadController` (same options). Sign: u_d is the damper's extra force on
    the primary, the body receives −u_d = −K_D ż_s − …: a body moving up is pushed
    down, the PD damps the body (K_D ≈ 11 × the body's critical damping, the
    "overdamped step response" of the paper) and its reaction goes into the primary.

    With ``observe="sensors"`` z_s is not measured (the gap and the travel give
    z_s − z_t, not z_s). The PD gets the complementary estimate
    :func:`baselines.design.body_position_estimator`,
    ``ẑ_s = (a_s + (2εs + ε²)(z_s − z_t))/(s + ε)²`` from the body accelerometer, the
    travel and the gap (ε = ``leak_rad_s`` = 1 rad/s, 0.16 Hz, below the 0.5 Hz of the
    longest track waves the env draws): the accelerometer integrated twice above ε,
    the body's position relative to the track below ε. It equals z_s above ε, does
    not drift, and holds the body to the track at very low frequency. (A plain leaky
    double integrator ``a_s/(s + ε)²`` leaves the loop a slow, nearly unstable mode.)

    Stability at 200 Hz (:meth:`closed_loop_eigenvalues`, linear corner):

    * The PD alone (without the lead) destabilises the sampled loop (|z| ≈ 1.01: the
      K_D feedback, 7e5/1325 = 528 rad/s on the body velocity, is too fast for a 5 ms
      step). With the lead, as the paper uses it, the Tustin loop is stable
      (|z|max = 0.9946, ideal and physical), so the paper's gains are kept.
    * With sensors, Tustin on the estimator + PD chain gives an unstable sampled loop
      with the physical actuator's 30 Hz lag (|z| = 1.0069 at 12.3 Hz; the
      continuous loop is stable). That chain is our construction, not the paper's, so
      with sensors it is discretised by backward differences by default
      (``pd_discretisation="backward_diff"``: |z|max = 0.9974 in both modes, and a lower
      body acceleration in ideal mode); ``pd_discretisation="tustin"`` restores the
      other. The lead is Tustin (option ``discretisation``).

    With ``actuators="physical"`` this controller is worse than passive on
    ``roughness``: the PD's large K_D asks for forces that the dissipative damper
    realises only by switching between c_min and c_max, and the lead saturates at
    F_max = 5 kN.
    """

    name = "lead_pd"
    OPTION_NAMES = LeadController.OPTION_NAMES + ("pd_proportional_N_per_m", "pd_derivative_N_s_per_m",
                                                  "pd_filter_time_constant_s", "leak_rad_s", "pd_discretisation")

    def _damper_filter(self, spec, pd, rows, names, discretisation):
        cls = type(self).__name__
        known = set(self.OPTION_NAMES) - set(LeadController.OPTION_NAMES)
        unknown = sorted(set(pd) - known)
        if unknown:
            raise ValueError(f"{self.name}: unknown option(s) {unknown}")
        kp = check_positive(cls, "pd_proportional_N_per_m",
                             pd.get("pd_proportional_N_per_m", design.PD_PROPORTIONAL_N_PER_M), allow_zero=True)
        kd = check_positive(cls, "pd_derivative_N_s_per_m",
                             pd.get("pd_derivative_N_s_per_m", design.PD_DERIVATIVE_N_S_PER_M), allow_zero=True)
        tf = check_positive(cls, "pd_filter_time_constant_s",
                             pd.get("pd_filter_time_constant_s", design.PD_FILTER_TIME_CONSTANT_S))
        leak = check_positive(cls, "leak_rad_s", pd.get("leak_rad_s", DEFAULT_LEAK_RAD_S))
        method = pd.get("pd_discretisation")
        if method is None:
            method = "tustin" if spec.observe == "state" else "backward_diff"
        check_method(cls, "pd_discretisation", method)
        self.pd = design.pd_tf(kp, kd, tf)
        if spec.observe == "state":
            rows.append([(1.0, "z_s")])
            names.append("z_s")
            chain = control.ss(self.pd)
        else:
            rows.extend([[(1.0, "body_acceleration")], [(1.0, "suspension_travel")], [(1.0, "air_gap_deviation")]])
            names.extend(["body_acceleration", "suspension_travel", "air_gap_deviation"])
            chain = control.series(design.body_position_estimator(leak), control.ss(self.pd))
        self._pd_options = dict(pd_proportional_N_per_m=kp, pd_derivative_N_s_per_m=kd,
                                pd_filter_time_constant_s=tf, leak_rad_s=leak, pd_discretisation=method)
        return design.discretise(chain, spec.control_dt_s, method)

    def __init__(self, spec: EnvSpec, **options):
        super().__init__(spec, **options)
        self.options.update(self._pd_options)
