"""A clairvoyant bound: the least Wk any controller could reach knowing the whole track, as one sparse QP.

For one track realisation and one hardware point, :func:`clairvoyant` solves a single QP over the
whole episode (every control step at once, OSQP, sparse) on the linearised pod
(:func:`hyperloop_env.model.linear.pod_state_space`, the k_xz drag-pitch coupling included) with

* the actuator's force limit as a box on its command, ``|F_cmd| ≤ F_max``, and its first-order
  lag as a state (``Ḟ_a = (F_cmd − F_a)/τ``),
* the semi-active damper: its command ``|u_c| ≤ D`` (``damper_force_range_N``), its realised
  command ``u_d`` a state behind the damper's lag, and its dissipative set (below),
* the evaluator's digital Wk filter (:func:`baselines.preview_model.digital_weighting_ss`, the
  second-order sections :func:`hyperloop_env.metrics.criteria.weighting_sos` gives
  ``scipy.signal.sosfilt``) as augmented states, per corner, started from rest, so that the
  objective ``Σ_k Σ_corners y_Wk,k²`` is exactly 2T × (the evaluator's ``wk_rms_m_s2``)² of the
  model's mean-over-the-step body accelerations (the env's accelerometer),
* the episode-end limits the env enforces: ``|z_s − z_p| ≤`` the travel limit and the gap above
  ``min_gap_m``, at every step,

discretised exactly for the env's zero-order hold on the commands (matrix exponential; the lags
are exact for a held command, as in the env) with the guideway height first-order-held between
control steps (the env reads it continuously: part of the linearisation gap).

The damper's dissipative set is not convex: the force on the primary ``F_b = b_s v + u`` must lie
between ``c_min v`` and ``c_max v`` (v = ż_s − ż_p), a pair of sectors whose convex hull, once
the force range bounds them, is the whole strip ``|u| ≤ D``. Two convexifications, both
computed, are reported separately, and neither is passed off as the other:

``"relaxed"`` — the convex hull: the damper's offset force is any piecewise-constant
    ``|u_k| ≤ D``, applied at once (no lag, no passivity). Every force the real damper can
    apply lies in it, so its optimum is a **lower bound** on the Wk of every controller on the
    linear model (over commands held per control step): this is ``clairvoyant_bound``.
    It is loose (the "damper" becomes a second, larger active actuator).
``"sequential"`` — the sign of v at each step fixed from the previous iterate, which makes the
    set the linear constraints ``c_min v ≤ b_s v + u_d ≤ c_max v`` (sign-reversed where v < 0)
    on the lagged realised command, and the QPs iterated (a step the previous QP pinned to v = 0
    has its sign flipped, so a zero crossing can move; each QP's start is feasible for the next,
    so the objective never rises along a chain). A chain starts from the passive run's signs, and
    (``start_signs``) from others: :func:`signs_from_record` of a reference controller's rollout
    on the same track (the hardware study starts one from the reference with the lowest Wk
    there); the best chain is kept. Each iterate is a damper trajectory the real, lagged,
    dissipative damper can follow (at the control instants) — **feasible, not a bound**: an
    upper estimate of the clairvoyant optimum, the best Wk found with hindsight. The QPs also
    keep |θ| within 0.8 × the env's pitch limit (:data:`PITCH_MARGIN`; a 50 kN plan otherwise
    pitches the body past the env's 2°).

The true clairvoyant optimum on the linear model lies between the two. Both are a whole-episode
QP (no windows): at the default 5 s / 5 ms about 28 000 variables (the Wk outputs eliminated into
the cost).

Realising the plan on the nonlinear env
---------------------------------------
:func:`replay` plays the plan's (F_cmd, u_c) open loop. On the nonlinear pod with a large actuator
it drifts (2 s of seed 8,500,000 at 50 kN / 30 Hz: QP 0.101 m/s², open-loop replay 0.362). The
hindsight controller (:func:`hindsight_controller`, what the hardware study's ``clairvoyant`` row
and the benchmark's ``--bound`` report) closes the loop: :func:`replay_closed_loop` plays
``a = a_plan − K (X − X_plan)`` on the actuators (the dampers keep the planned commands), with X
the model's state formed from the env's exact-state observation (``observe="state"``: the body
corners give z_c and θ, the dampers' lag is replayed on the commands sent, the Wk filter runs on
the observed body accelerations as the evaluator's) and K a discrete LQR gain of the same model
(:func:`tracking_gain`: the Wk of the deviation, its travel, the actuator effort); the best of a
few gains (:data:`REPLAY_GAINS`, the open loop among them) on the realised Wk is kept, all being
one controller family chosen with hindsight like the plan. Same track, 50 kN / 30 Hz: 0.210
closed loop (the lqg-started chain, travel weight 100) against lqg 0.267, preview_lqr 0.347 and
mpc 0.343; at 2.5 kN / 30 Hz, where the plan saturates the actuator and feedback has no room, the
open loop stays best (0.760 against the QP's 0.714 and mpc 0.781).

:func:`episode_clairvoyant` is the benchmark's ``--bound`` (registered in
:mod:`hyperloop_env.plugins` by :func:`register`): the hindsight controller of one evaluated episode
(starts: passive and ``preview_lqr``'s signs), cached on disk; about 28 s of one core per 5 s episode
at the default hardware.

As measured, the relaxed bound is nearly vacuous: with the hull's lag-free ±D "damper" beside the
actuator the whole track can be cancelled, and its optimum falls towards 0 as OSQP's tolerance
tightens (2 s of seed 8,500,000 at 50 kN / 200 Hz: 0.071, 0.030, 0.0031 m/s² at eps 1e-3, 1e-4,
1e-5). It is a valid lower bound, and a useless one: what knowing the track is worth with real
hardware is measured by the sequential iterate, not by it. Its returned actions simulated on the
model (``wk_rms_m_s2``) drift from the QP's own states over a long horizon at OSQP's tolerance
(1 s of seed 8,700,000 at 50 kN / 200 Hz: 0.21 m/s² at eps 1e-4, where OSQP's objective,
``objective_wk_rms_m_s2``, is below the sequential plan's 0.017); the bound is the objective, up to
the tolerance on the dynamics. A tighter convex relaxation of the damper's sector (an
S-lemma/SDP one) is not attempted here.

The package
-----------
Its modules, each importing only those listed after it: :mod:`.episodes` (one env episode: its
track, :func:`hindsight_controller`, :func:`clairvoyant_for_env` and the benchmark's cached
:func:`episode_clairvoyant`), :mod:`.realisation` (:func:`replay`, :func:`replay_closed_loop`,
:func:`tracking_gain`, :func:`hindsight_replay`) and :mod:`.qp` (:func:`clairvoyant_model`,
:func:`clairvoyant`, :func:`signs_from_record`).
"""

# the hindsight controller's pitch margin and the benchmark's --bound (applies, episode_clairvoyant, register and
# their settings)
from .episodes import (  # noqa: F401
    EPISODE_CLAIRVOYANT_VERSION,
    EPISODE_ITERATIONS,
    EPISODE_START_REFERENCE,
    PITCH_MARGIN,
    applies,
    clairvoyant_for_env,
    episode_clairvoyant,
    episode_track,
    hindsight_controller,
    pitch_limit,
    register,
)
from .qp import ClairvoyantModel, ClairvoyantResult, clairvoyant, clairvoyant_model, signs_from_record
from .realisation import REPLAY_GAINS, hindsight_replay, replay, replay_closed_loop, tracking_gain

__all__ = ["ClairvoyantModel", "ClairvoyantResult", "clairvoyant_model", "clairvoyant", "episode_track",
           "replay", "clairvoyant_for_env", "tracking_gain", "replay_closed_loop", "signs_from_record",
           "hindsight_replay", "hindsight_controller", "REPLAY_GAINS", "PITCH_MARGIN", "pitch_limit",
           "applies", "episode_clairvoyant", "register", "EPISODE_CLAIRVOYANT_VERSION", "EPISODE_ITERATIONS",
           "EPISODE_START_REFERENCE"]
