"""Linear models of the quarter suspension and the pod (python-control), built from the parameters.

Independent of the compiled right-hand sides of :mod:`hyperloop_env.model.physics` (which
re-exports these functions), so that linearising the nonlinear model checks something.
"""

from __future__ import annotations

import numpy as np

from hyperloop_env.model.kernel_row import drag_force
from hyperloop_env.model.params import QuarterParams, VehicleParams


def quarter_matrices(q: QuarterParams, k_m: float | None = None):
    m_p, m_s = q.primary_mass_kg, q.secondary_mass_kg
    k_s, b_s = q.secondary_stiffness_N_per_m, q.secondary_damping_N_s_per_m
    k_m = q.magnetic_stiffness_N_per_m if k_m is None else k_m
    # eq. 10a/10b, x = [z_p, ż_p, z_s, ż_s]
    A = np.array(
        [
            [0, 1, 0, 0],
            [-(k_s + k_m) / m_p, -b_s / m_p, k_s / m_p, b_s / m_p],
            [0, 0, 0, 1],
            [k_s / m_s, b_s / m_s, -k_s / m_s, -b_s / m_s],
        ],
        dtype=float,
    )
    # inputs u = [z_t, F_a (on primary, reaction on body), F_d (damper offset, same placement)]
    B = np.array([[0, 0, 0], [k_m / m_p, 1 / m_p, 1 / m_p], [0, 0, 0], [0, -1 / m_s, -1 / m_s]], dtype=float)
    return A, B


def quarter_state_space(q: QuarterParams | None = None, k_m: float | None = None):
    """Linear 2-DOF quarter suspension (eq. 10) as a python-control StateSpace.

    States ``[z_p, ż_p, z_s, ż_s]``; inputs ``[z_t, F_a, F_d]`` (track, actuator force,
    damper force offset, both on the primary with reaction on the body); outputs
    ``[z_p, z_s, z̈_s, z_s − z_p, h − h0]``.
    """
    import control

    q = q or QuarterParams()
    A, B = quarter_matrices(q, k_m)
    C = np.array([[1, 0, 0, 0], [0, 0, 1, 0], A[3], [-1, 0, 1, 0], [1, 0, 0, 0]], dtype=float)
    D = np.zeros((5, 3))
    D[2] = B[3]
    D[4, 0] = -1.0
    return control.ss(A, B, C, D, inputs=["z_t", "F_a", "F_d"], outputs=["z_p", "z_s", "a_s", "travel", "gap_dev"],
                      states=["z_p", "zdot_p", "z_s", "zdot_s"], name="quarter")


def quarter_transfer_functions(q: QuarterParams | None = None):
    """G_p = Z_p/Z_t and G_s = Z_s/Z_t of eq. 11 and 12, as python-control TransferFunctions."""
    import control

    q = q or QuarterParams()
    m_p, m_s = q.primary_mass_kg, q.secondary_mass_kg
    k_s, b_s, k_m = q.secondary_stiffness_N_per_m, q.secondary_damping_N_s_per_m, q.magnetic_stiffness_N_per_m
    den = [m_p * m_s, (m_p + m_s) * b_s, (m_p + m_s) * k_s + k_m * m_s, k_m * b_s, k_m * k_s]
    G_p = control.tf([k_m * m_s, k_m * b_s, k_m * k_s], den, name="G_p")  # eq. 11
    G_s = control.tf([k_m * b_s, k_m * k_s], den, name="G_s")  # eq. 12
    return G_p, G_s


def pod_state_space(v: VehicleParams | None = None):
    """Linear vertical model of the 3-DOF pod (eq. 14 generalised with the secondary suspensions).

    States ``[z_c, ż_c, θ, θ̇, z_pf, ż_pf, z_pr, ż_pr]`` (the vertical subset of
    ``POD_STATE``, at constant speed), inputs ``[z_tf, z_tr, F_af, F_ar, F_df, F_dr]``.
    Built from the mass, damping and stiffness matrices, independently of the
    compiled right-hand side, so that the test linearising the nonlinear model
    checks something.
    """
    import control

    v = v or VehicleParams()
    q = v.corner_params
    m, I, L2 = v.body_mass_kg, v.pitch_inertia_kg_m2, 0.5 * v.spacing_m
    m_p, k_s, b_s, k_m = q.primary_mass_kg, q.secondary_stiffness_N_per_m, q.secondary_damping_N_s_per_m, q.magnetic_stiffness_N_per_m
    # generalised coordinates g = [z_c, θ, z_pf, z_pr]; body corner z_sf = z_c + L2 θ, z_sr = z_c − L2 θ
    M = np.diag([m, I, m_p, m_p])
    Ks = np.zeros((4, 4))
    for c, sgn in enumerate((1.0, -1.0)):
        # relative deflection d = z_s − z_p as a row over g
        d = np.array([1.0, sgn * L2, 0.0, 0.0])
        d[2 + c] = -1.0
        Ks += k_s * np.outer(d, d)
    Cs = Ks / k_s * b_s
    Km = np.diag([0, 0, k_m, k_m])
    # the drag in the levitation plane (lever H) falls with the gap: ∂F_D/∂z_p = −α F_D0 (eq. 15, K_xz).
    # Eq. 14 drops it; the nonlinear model keeps it, so the linear model must too.
    F_D0 = float(drag_force(q.nominal_speed_m_s, q.equilibrium_gap_m, q.levitation))
    k_xz = v.drag_lever_arm_m * q.levitation.decay_rate_per_m * F_D0
    Km[1, 2] = Km[1, 3] = -k_xz
    K = Ks + Km
    Minv = np.linalg.inv(M)
    A = np.zeros((8, 8))
    A[0::2, 1::2] = np.eye(4)
    A[1::2, 0::2] = -Minv @ K
    A[1::2, 1::2] = -Minv @ Cs
    # inputs: track (magnetic spring on primaries), forces on primary with reaction on body corner
    Bg = np.zeros((4, 6))
    Bg[2, 0] = k_m
    Bg[3, 1] = k_m
    Bg[1, 0] = Bg[1, 1] = -k_xz
    for c, sgn in enumerate((1.0, -1.0)):
        for col in (2 + c, 4 + c):
            Bg[2 + c, col] = 1.0
            Bg[0, col] = -1.0
            Bg[1, col] = -sgn * L2
    B = np.zeros((8, 6))
    B[1::2] = Minv @ Bg
    C = np.eye(8)
    D = np.zeros((8, 6))
    return control.ss(A, B, C, D, states=["z_c", "zdot_c", "theta", "thetadot", "z_pf", "zdot_pf", "z_pr", "zdot_pr"],
                      inputs=["z_tf", "z_tr", "F_af", "F_ar", "F_df", "F_dr"], name="pod")
