"""Python entry points of the compiled kernels: batch steppers and right-hand sides.

:func:`quarter_step` and :func:`pod_step` check and pack their arguments (states,
commands, parameter rows, tracks) and run the batched compiled steppers of
:mod:`hyperloop_env.model.physics`; :func:`quarter_derivative` and :func:`pod_derivative`
evaluate one right-hand side (for ``solve_ivp`` and linearisation).
"""

from __future__ import annotations

import numpy as np

# PARALLEL_OK is read from the physics module at each call: a process forked after GNU OpenMP started clears it.
from hyperloop_env.model import physics as _physics
from hyperloop_env.model.physics import (
    N_PARAMS,
    n_signals,
    pod_rhs,
    pod_step_parallel,
    pod_step_serial,
    quarter_rhs,
    quarter_step_parallel,
    quarter_step_serial,
)


def _as_batch(a, ndim, name, dtype=np.float64):
    arr = np.ascontiguousarray(a, dtype=dtype)
    if arr.ndim == ndim - 1:
        arr = arr[None]
    if arr.ndim != ndim:
        raise ValueError(f"{name} must have {ndim - 1} or {ndim} dimensions, got shape {arr.shape}")
    return arr


def _track_arrays(tracks, batch):
    if not isinstance(tracks, (list, tuple)):
        tracks = [tracks] * batch
    if len(tracks) != batch:
        raise ValueError(f"got {len(tracks)} tracks for a batch of {batch}")
    n = max(t.grid.size for t in tracks)
    grids = np.zeros((batch, n))
    for i, t in enumerate(tracks):
        grids[i, : t.grid.size] = t.grid
        grids[i, t.grid.size :] = t.grid[-1]
    x0s = np.array([t.x0_m for t in tracks], dtype=float)
    dxs = np.array([t.dx_m for t in tracks], dtype=float)
    feats = np.stack([t.features.ravel() for t in tracks])  # (B, 4K): the compiled lookup takes flat rows
    return grids, x0s, dxs, feats


def _check_finite(name, arr):
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")


def quarter_step(states, positions_m, speeds_m_s, actions, params, tracks, dt_s, substeps, parallel=False,
                 signals=None):
    """Advance a batch of quarter suspensions by one control step, in place.

    Parameters
    ----------
    states : ndarray (B, 5)
        ``[z_p, ż_p, z_s, ż_s, F_a]``; updated in place.
    positions_m, speeds_m_s : ndarray (B,)
        Position along the track and speed, held over the step.
    actions : ndarray (B, 2)
        ``[actuator, damper]`` commands in [-1, 1] (clipped).
    params : ndarray (B, N_PARAMS) or (N_PARAMS,)
        From :func:`quarter_param_vector`.
    tracks : TrackProfile or list of B of them.
    signals : ndarray (B, n_signals(1)), optional
        The previous step's signals: they carry the damper lag's state (``damper_command_N``,
        the realised damper command). None: the damper starts from its passive 0.

    Returns
    -------
    states, positions, signals
        The advanced states (the input array when it was already float64 (B, 5)), the new
        positions, and signals (B, n_signals(1)); see ``CORNER_SIGNALS`` and ``VEHICLE_SIGNALS``.
    """
    states = _as_batch(states, 2, "states")
    B = states.shape[0]
    actions = _as_batch(actions, 2, "actions")
    _check_finite("states", states)
    _check_finite("actions", actions)
    params = np.ascontiguousarray(np.broadcast_to(params, (B, N_PARAMS)))
    grids, x0s, dxs, feats = _track_arrays(tracks, B)
    sig = np.zeros((B, n_signals(1))) if signals is None else np.array(signals, dtype=float).reshape(B, n_signals(1))
    pos = np.ascontiguousarray(np.broadcast_to(positions_m, (B,)), dtype=float).copy()
    spd = np.ascontiguousarray(np.broadcast_to(speeds_m_s, (B,)), dtype=float)
    fn = quarter_step_parallel if parallel and _physics.PARALLEL_OK else quarter_step_serial
    fn(states, pos, spd, actions, params, grids, x0s, dxs, feats, float(dt_s), int(substeps), sig)
    return states, pos, sig


def pod_step(states, vref_m_s, dvref_m_s2, actions, params, tracks, dt_s, substeps, parallel=False, signals=None):
    """Advance a batch of 3-DOF pods by one control step, in place.

    ``states`` (B, 12) as ``POD_STATE``; ``vref_m_s``/``dvref_m_s2`` (B,) the speed
    reference and its slope over the step; ``actions`` (B, 4) =
    ``[act_front, damp_front, act_rear, damp_rear]`` in [-1, 1].
    Returns ``(states, signals)`` with signals (B, n_signals(2)).
    """
    states = _as_batch(states, 2, "states")
    B = states.shape[0]
    actions = _as_batch(actions, 2, "actions")
    _check_finite("states", states)
    _check_finite("actions", actions)
    params = np.ascontiguousarray(np.broadcast_to(params, (B, N_PARAMS)))
    grids, x0s, dxs, feats = _track_arrays(tracks, B)
    sig = np.zeros((B, n_signals(2))) if signals is None else np.array(signals, dtype=float).reshape(B, n_signals(2))
    vr = np.ascontiguousarray(np.broadcast_to(vref_m_s, (B,)), dtype=float)
    dvr = np.ascontiguousarray(np.broadcast_to(dvref_m_s2, (B,)), dtype=float)
    fn = pod_step_parallel if parallel and _physics.PARALLEL_OK else pod_step_serial
    fn(states, vr, dvr, actions, params, grids, x0s, dxs, feats, float(dt_s), int(substeps), sig)
    return states, sig


def quarter_derivative(state, position_m, speed_m_s, actuator_force_N, damper_command_N, params, track):
    """Right-hand side of one quarter suspension (for solve_ivp and linearisation).

    ``actuator_force_N`` is the actuator's commanded force (its state follows with the
    lag), ``damper_command_N`` the damper's offset from the passive ``b_s`` force.
    """
    y = np.ascontiguousarray(state, dtype=float)
    dy = np.empty(5)
    f = np.empty(5)
    quarter_rhs(y, float(position_m), float(speed_m_s), float(actuator_force_N), float(damper_command_N),
                 np.asarray(params, float), track.grid, float(track.x0_m), float(track.dx_m), track.features.ravel(), dy, f)
    return dy


def pod_derivative(state, vref_m_s, dvref_m_s2, actuator_forces_N, damper_commands_N, params, track):
    """Right-hand side of one pod (for solve_ivp and linearisation)."""
    y = np.ascontiguousarray(state, dtype=float)
    dy = np.empty(12)
    f0 = np.empty(5)
    f1 = np.empty(5)
    pod_rhs(y, float(vref_m_s), float(dvref_m_s2), float(actuator_forces_N[0]), float(actuator_forces_N[1]),
             float(damper_commands_N[0]), float(damper_commands_N[1]), np.asarray(params, float),
             track.grid, float(track.x0_m), float(track.dx_m), track.features.ravel(), dy, f0, f1)
    return dy
