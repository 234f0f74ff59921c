"""Single Gymnasium environments: the 3-DOF pod and the quarter suspension."""

from __future__ import annotations

from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hyperloop_env.envs import tasks
from hyperloop_env.envs.config import (
    Actuators,
    EnvConfig,
    PodConfig,
    QuarterConfig,
    Scenario,
    SensorNoise,
    SpeedProfile,
)
from hyperloop_env.envs.core import SuspensionCore
from hyperloop_env.model import physics as ph
from hyperloop_env.model.params import QuarterParams, VehicleParams

_NC = ph.N_CSIG

#: observation bounds: finite (Gymnasium's checker warns on ±inf) and far beyond any physical value
OBS_BOUND = np.float32(1e9)

_INFO_KEYS = (
    ("body_acc_m_s2", ph.S_BODY_ACC),
    ("primary_acc_m_s2", ph.S_PRIM_ACC),
    ("air_gap_m", ph.S_GAP),
    ("track_m", ph.S_TRACK),
    ("suspension_travel_m", ph.S_TRAVEL),
    ("actuator_force_N", ph.S_ACT),
    ("damper_force_N", ph.S_DAMP),
    ("actuator_power_W", ph.S_POWER),
    ("damper_command_N", ph.S_DAMP_CMD),
    ("actuator_power_mean_W", ph.S_POWER_MEAN),  # the powers' means over the control step (physics.CORNER_SIGNALS)
    ("actuator_abs_power_mean_W", ph.S_ABS_POWER_MEAN),
    ("damper_power_mean_W", ph.S_DAMP_POWER_MEAN),
)
# one gather puts the per-corner signals signal-major, so each info entry is a plain slice
INFO_GATHER = {
    n: np.array([c * _NC + k for _, k in _INFO_KEYS for c in range(n)] + [n * _NC + 0, n * _NC + 2, n * _NC + 3])
    for n in (1, 2)
}


INFO_NAMES = tuple(name for name, _ in _INFO_KEYS)


def build_info(sig: np.ndarray, n_corners: int, time_s, terms: np.ndarray, status, cost=0.0) -> dict:
    """``info`` of one pod from its signal row (copied, so later steps cannot change it)."""
    s = sig[INFO_GATHER[n_corners]]
    n = len(_INFO_KEYS) * n_corners
    info = dict(zip(INFO_NAMES, s[:n].reshape(len(_INFO_KEYS), n_corners)))  # rows are views of the copy
    pitch, speed, pos = s[n:].tolist()
    info["pitch_rad"] = pitch
    info["speed_m_s"] = speed
    info["position_m"] = pos
    info["time_s"] = float(time_s)
    info["reward_terms"] = dict(zip(tasks.REWARD_TERMS, terms.tolist()))
    info["cost"] = float(cost)
    info["termination"] = tasks.TERMINATION_REASONS[int(status)]
    return info


class _SuspensionEnv(gym.Env):
    """Common machinery; see :class:`PodEnv` for the manual."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}
    config_cls: type[EnvConfig] = PodConfig
    n_corners = PodConfig.n_corners

    def __init__(self, config: EnvConfig):
        if not isinstance(config, self.config_cls):
            raise TypeError(f"{type(self).__name__} takes a {self.config_cls.__name__}, got {config!r}")
        render_mode = config.render_mode
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        self.config = config
        self.core = SuspensionCore(self.n_corners, 1, **config.core_kwargs())
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.core.n_act,), dtype=np.float32)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(self.core.n_obs_env,), dtype=np.float32)
        self.control_dt_s = self.core.control_dt_s
        self.metadata = dict(self.metadata, render_fps=int(round(1.0 / self.control_dt_s)))
        self.observation_labels = (tasks.observation_labels(self.n_corners, self.core.observe == "state")
                                   + self.core.preview_labels())
        self._obs_buf = np.zeros((1, self.core.n_obs_env), dtype=np.float32)
        self._act = self.core.actions[0]
        self._renderer = None
        self._needs_reset = True

    # Gymnasium API -------------------------------------------------------------
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.core.rngs[0] = self.np_random
        scenario, track = self.core.apply_reset_options(options)
        self.core.reset_one(0, scenario=scenario, track=track)
        self._needs_reset = False
        info = build_info(self.core.sig[0], self.n_corners, 0.0, self.core.terms[0], 0)
        return self._observation(), info

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("call reset() before step(): the env has no episode yet")
        a = np.asarray(action)
        if a.shape != self._act.shape:
            raise ValueError(f"action must have shape {self._act.shape}, got {a.shape}")
        if a.dtype.kind not in "fiu":
            raise ValueError(f"action must be numeric, got dtype {a.dtype}")
        core = self.core
        self._act[:] = a
        if not core.step():  # the kernel checks the action and leaves the pod alone if it is not finite
            core.status[0] = 0.0
            raise ValueError(f"action contains NaN or inf: {a!r}")
        status = int(core.status[0])
        if self.render_mode == "human":  # pragma: no cover - no human mode yet
            self.render()
        return (
            self._observation(),
            float(core.reward[0]),
            status > 0,
            status <= 0 and bool(core.elapsed[0] >= core.max_steps),  # the end of episode_s (the track's end)
            build_info(core.sig[0], self.n_corners, core.time_s[0], core.terms[0], status, core.cost[0]),
        )

    def _observation(self) -> np.ndarray:
        core = self.core
        if core.preview_steps == 0:
            return core.obs[0].astype(np.float32)
        buf = self._obs_buf
        buf[0, : core.n_obs] = core.obs[0]
        core.fill_preview(buf)
        return buf[0].copy()

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._act = self.core.actions[0]  # a view, which pickling turned into a copy

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array' to make()")
            return None
        from hyperloop_env.envs.render import render_frame

        return render_frame(self)

    def close(self):
        self._renderer = None

    # convenience ---------------------------------------------------------------
    @property
    def track(self):
        """The current episode's :class:`~hyperloop_env.model.track.TrackProfile`."""
        return self.core.tracks[0]

    @property
    def physics_state(self) -> np.ndarray:
        """Copy of the physics state (``physics.POD_STATE`` or ``QUARTER_STATE``)."""
        return self.core.states[0].copy()


class PodEnv(_SuspensionEnv):
    """Nonlinear 3-DOF Hyperloop pod on Inductrack magnetic levitation.

    ## Description
    A planar pod (surge X, heave z_c, pitch θ) on two corners, front and rear,
    L apart (default L = 2√(I_θ/m) = 0.637 m, where the corners decouple). Each corner
    has a primary mass m_p = 50 kg on the nonlinear Inductrack lift of eq. 1a (the
    "magnetic spring" of eq. 9 when linearised), a secondary spring k_s and damper b_s
    to the body (Table 2), a primary actuator and a semi-active damper. The pod runs
    at 150 m/s over a guideway whose roughness is drawn from the PSD of eq. 17
    (A/Ω², A = 1e-6 m). The task is ride comfort: keep the body's vertical
    acceleration small without hitting the guideway. Displacements are perturbations
    about equilibrium, z up, θ positive nose up; corner 0 is the front.
    See ``docs/model.md`` for the equations and the resolution of the paper's gaps.

    ## Action Space
    ``Box(-1, 1, (4,), float32)``; out-of-range values are clipped.

    | idx | action | unit after scaling |
    |-----|--------|--------------------|
    | 0 | front primary actuator force, ×F_max | N |
    | 1 | front damper command: force b_s·v ± ×F_d | N |
    | 2 | rear primary actuator force | N |
    | 3 | rear damper command | N |

    The all-zeros action is exactly the passive suspension of Table 2 (actuator off,
    damper at b_s). ``actuators="physical"`` (default): F_max = 5 kN with a 30 Hz
    first-order lag; the damper's command reaches it through a 10 Hz first-order lag
    (an MR or valve damper's ~15 ms response; ``info["damper_command_N"]`` is the realised
    command) and its force is projected onto the dissipative set
    {c·v : 5e3 ≤ c ≤ 8e4 N s/m}. ``actuators="ideal"``: F_max = 50 kN, no lags, any damper
    force (the paper's ideal actuators). F_d = 20 kN in both.

    ## Observation Space
    ``Box(-1e9, 1e9, float32)`` (i.e. unbounded in practice), SI units. ``observe="sensors"`` (default, 16 values,
    with Gaussian noise and an optional delay):

    | idx | observation | unit | noise std |
    |-----|-------------|------|-----------|
    | 0 / 5 | air gap deviation h − h0, front / rear | m | 1e-5 |
    | 1 / 6 | suspension travel z_s − z_p | m | 1e-5 |
    | 2 / 7 | suspension travel rate | m/s | 1e-3 |
    | 3 / 8 | body vertical acceleration at the corner | m/s² | 1e-2 |
    | 4 / 9 | primary (magnet) vertical acceleration | m/s² | 1e-2 |
    | 10 | pitch rate | rad/s | 1e-4 |
    | 11 | speed deviation V − V_ref | m/s | 1e-2 |
    | 12 / 13 | body vertical velocity estimate, front / rear: the noisy accelerometer (3 / 8) through a leaky integrator, τ = 2 s (a 0.08 Hz high-pass against drift), as an on-board filter would form it | m/s | (its input's) |
    | 14 / 15 | actuator force (load cell), front / rear | N | 10 |

    With 12–15 the sensors carry (noisy, high-passed) every state of a corner that the
    full-state LQR uses: gap deviation, travel, and the body and primary velocities.

    ``observe="state"`` (13 values, exact): per corner (front 0–5, rear 6–11)
    ``z_p [m], ż_p [m/s], z_s [m], ż_s [m/s], z_t [m] (track under the corner),
    F_a [N] (actuator force)``, then 12: ``V − V_ref [m/s]``.
    ``env.unwrapped.observation_labels`` lists (name, unit) for each index.

    With ``preview_s`` > 0 (guideway preview; default 0: the observation is unchanged),
    ``N = preview_s / control_dt_s`` values per corner are appended after either set, front
    block then rear: the surveyed track heights z_t [m] at the positions the corner reaches
    after 1, …, N control steps at its current speed (a real guideway is surveyed), plus a
    static survey error of std ``preview_noise_m`` drawn per episode on a 0.25 m grid.

    ## Rewards
    ``r = −(ā/a_ref)² − w_u⟨(F_a/F_max)²⟩ − w_x⟨(Δ/Δ_max)²⟩ − w_h⟨((h−h0)/(h0−h_min))²⟩ − w_d⟨a_d²⟩``,
    averages over the corners; ā is the body acceleration (``reward_weighting="none"``)
    or its ISO 2631-1 Wk-weighted value (``"wk"``). Defaults a_ref = 1 m/s²,
    w_u = 0.01, w_x = 0.1, w_h = 0.1, w_d = 0 (a_d: the damper command; free by default, as in
    the paper). A step that terminates the episode adds ``−c_T·(steps left)`` (the
    ``termination`` term, c_T = ``termination_penalty`` = 50), so ending an episode early
    never scores better than surviving it. The six terms are in ``info["reward_terms"]``.

    ## Cost
    ``info["cost"]`` ≥ 0 (Safety-Gymnasium's convention, separate from the reward): per
    step, the number of corners with |suspension travel| > ``cost_travel_m`` (30 mm) plus
    those with |h − h0| > ``cost_gap_deviation_m`` (20 mm): soft limits inside the hard ones,
    for constrained RL.

    ## Starting State
    Static equilibrium (all perturbations zero) at V = V_ref(0); the random roughness
    fades in over the first 20 m, so nothing jumps at t = 0. Each reset draws a new
    track (and, with ``domain_randomization``, new m_p, m_s, Λ_L) from the env's
    seeded generator.

    ## Episode End
    Terminated on contact (air gap ≤ ``min_gap_m`` = 5 mm at either corner, reason
    ``"contact"``), on the suspension travel limit (|z_s − z_p| ≥ ``travel_limit_m``
    = 40 mm, ``"travel_limit"``), where the model stops being valid: lift-off (air gap ≥
    ``max_gap_m``, default h0 + 2 ln(10)/α = 80 mm, where the lift of eq. 1a has fallen to
    1 % of its value at h0, ``"gap_range"``) or |pitch| ≥ ``max_pitch_rad`` (2°,
    ``"pitch_limit"``), or on a non-finite state (``"non_finite"``);
    ``info["termination"]`` says which (docs/model.md, *Episode end*, gives the reasoning).
    A ``speed_profile`` that accelerates or brakes faster than the pod can without leaving
    that range (0.345 m/s² at the default parameters; ``env.unwrapped.core.max_acceleration_m_s2``)
    is refused at construction. Truncated at the end of ``episode_s`` (5 s:
    1000 steps at 200 Hz, also the registered ``max_episode_steps``; a shorter
    ``max_episode_steps`` truncates earlier, a longer one does not extend the episode).

    ## Arguments

    | argument | default | meaning |
    |----------|---------|---------|
    | actuators | "physical" | "physical", "ideal", an ActuatorParams, or a dict of its fields (e.g. from YAML) |
    | observe | "sensors" | "sensors" or "state" |
    | scenario | "roughness" | one of roughness, bump_5mm, step_1mm, white_noise_1mm, combined_sines |
    | speed_m_s | 150.0 | constant speed reference [m/s], > 0 (its track within the limit below) |
    | speed_profile | None | (times_s, speeds_m_s) piecewise linear (≤ 100,000 points; held after the last, extended back to t = 0 along the first segment; positive and finite over the whole episode), or a callable t -> V (checked at each call) |
    | control_dt_s / substeps | 0.005 / 4 | control step [s]; RK4 substeps per control step, 1 to 1,000 (and enough to resolve the damper mode) |
    | episode_s | 5.0 | episode length [s]: the track is sized for it and the env truncates there (a shorter max_episode_steps truncates earlier); 1 to 10,000,000 control steps, its track ≤ 16,777,216 samples (0.25 m) per pod and ≤ 2 GiB over all pods |
    | roughness_A_m / roughness_form | 1e-6 / "eq17" | roughness level; "eq17" (A/Ω²) or "eq16" (literal) |
    | domain_randomization | 0.0 | ±fraction on m_p, m_s, Λ_L drawn per reset (paper: 0.2) |
    | sensor_noise | 1.0 | scale on the noise stds above, or an array of stds; 0 = exact; ≤ 1e6 |
    | sensor_delay_steps | 0 | sensor delay in control steps, 0 to 400 (and the pods' state rows ≤ 2 GiB in all) |
    | reward_weighting | "none" | "none" or "wk" (ISO 2631-1) |
    | acc_ref_m_s2, effort_weight, travel_weight, gap_weight, damper_weight | 1, 0.01, 0.1, 0.1, 0 | reward: a_ref ≥ 1e-6 m/s²; weights 0 to 1e6 |
    | travel_limit_m, min_gap_m | 0.04, 0.005 | episode-end limits [m]: travel ≥ 1e-6; 0 < min gap < h0 (36 mm) |
    | max_gap_m, max_pitch_rad | None (80 mm), 2° | model-validity episode-end limits: max gap > h0; 0 < pitch ≤ π/2 |
    | termination_penalty | 50.0 | c_T: reward per control step left, charged on termination; 0 to 1e6 (so no reward overflows) |
    | cost_travel_m, cost_gap_deviation_m | 0.03, 0.02 | soft limits of ``info["cost"]`` |
    | preview_s, preview_noise_m | 0.0, 0.0 | guideway preview [s] appended to the observation, ≤ 400 control steps; its survey error std [m], ≤ 1 |
    | vehicle | VehicleParams() | physical parameters |
    | render_mode | None | "rgb_array" |

    They are keyword-only, the fields of :class:`~hyperloop_env.envs.config.PodConfig`
    (``env.unwrapped.config`` holds them); an unknown name raises a TypeError that lists these.
    A value of the wrong type (a bool is not a number), out of its range or above its ceiling
    (the limits above, from :mod:`hyperloop_env.envs.limits`) raises a ValueError or TypeError
    naming the argument, the value and the limit, before anything is allocated. The native
    vector env (``gym.make_vec(..., vectorization_mode="vector_entry_point")``) takes at most
    65,536 pods (``num_envs``).

    ``reset(options={"scenario": name})`` switches scenario; ``options={"track": TrackProfile}``
    runs a given track; the native vector env also takes ``options={"tracks": [...]}``, one profile
    per pod (the stepped-sine sweeps of :mod:`hyperloop_env.analysis`).

    Power per corner in ``info``: ``actuator_power_W`` (F_a (ż_p − ż_s) at the step's end),
    ``actuator_power_mean_W`` and ``actuator_abs_power_mean_W`` (its signed and absolute means over
    the step's integration substeps) and ``damper_power_mean_W`` (what the damper dissipates).

    ## Example
    >>> import gymnasium as gym
    >>> import hyperloop_env  # registers the ids
    >>> env = gym.make("hyperloop_env/HyperloopPod-v1", actuators="ideal")
    >>> obs, info = env.reset(seed=0)
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

    ## Version History
    * v1: the semi-active damper follows its command through a 10 Hz first-order lag (physical
      mode); episodes end at lift-off (gap ≥ 80 mm) and at |pitch| ≥ 2°, and too-fast speed
      profiles are refused; a termination costs ``termination_penalty`` per step left (the
      ``termination`` reward term); ``info["cost"]`` (soft limits) and
      ``info["damper_command_N"]``; steps and bump edges are integrated at the right instant;
      the roughness generator has the specified variance in every octave on the env's own
      tracks; ``preview_s`` adds guideway preview. v0 is retired (no release depended on it;
      models trained there are evaluated on v1 with a warning).
    * v0: initial release.
    """

    config_cls = PodConfig
    n_corners = PodConfig.n_corners

    # the arguments are PodConfig's fields, listed here for help() and editors (tests/envs/test_env_config.py
    # keeps the two equal); locals() hands them over without a third copy of the names
    def __init__(
        self,
        *,
        actuators: Actuators = "physical",
        observe: Literal["sensors", "state"] = "sensors",
        scenario: Scenario = "roughness",
        speed_m_s: float = 150.0,
        speed_profile: SpeedProfile | None = None,
        control_dt_s: float = 0.005,
        substeps: int = 4,
        episode_s: float = 5.0,
        roughness_A_m: float = 1e-6,
        roughness_form: Literal["eq17", "eq16"] = "eq17",
        domain_randomization: float = 0.0,
        sensor_noise: SensorNoise | None = 1.0,
        sensor_delay_steps: int = 0,
        reward_weighting: Literal["none", "wk"] = "none",
        acc_ref_m_s2: float = 1.0,
        effort_weight: float = 0.01,
        travel_weight: float = 0.1,
        gap_weight: float = 0.1,
        damper_weight: float = 0.0,
        travel_limit_m: float = 0.04,
        min_gap_m: float = 0.005,
        max_gap_m: float | None = None,
        max_pitch_rad: float = 0.03490658503988659,
        termination_penalty: float = 50.0,
        cost_travel_m: float = 0.03,
        cost_gap_deviation_m: float = 0.02,
        preview_s: float = 0.0,
        preview_noise_m: float = 0.0,
        render_mode: Literal["rgb_array"] | None = None,
        vehicle: VehicleParams | None = None,
        **unknown: Any,
    ):
        super().__init__(PodConfig.from_arguments(locals(), unknown))


class QuarterSuspensionEnv(_SuspensionEnv):
    """One corner: the 2-DOF quarter suspension of eq. 10 (``linear=True``: the LTI model).

    ## Description
    Primary mass m_p on the Inductrack lift (nonlinear, eq. 1a; ``linear=True`` uses the
    magnetic spring k_m* of eq. 9), body mass m_s on k_s and b_s (Table 2), at a given
    speed over the track. Same conventions, scenarios, actuators, rewards and episode
    end as :class:`PodEnv`, with one corner.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: 0 primary actuator force, 1 damper command (see PodEnv).

    ## Observation Space
    ``observe="sensors"`` (7): air gap deviation [m], suspension travel [m], travel
    rate [m/s], body acceleration [m/s²], primary acceleration [m/s²], body velocity
    estimate [m/s], actuator force [N] (noise and estimate as in :class:`PodEnv`).
    ``observe="state"`` (6): z_p [m], ż_p [m/s], z_s [m], ż_s [m/s], z_t [m], F_a [N].

    ## Rewards, Starting State, Episode End
    As :class:`PodEnv`.

    ## Arguments
    As :class:`PodEnv`, with ``quarter`` (QuarterParams) instead of ``vehicle``, and
    ``linear`` (False): the fields of :class:`~hyperloop_env.envs.config.QuarterConfig`.

    ## Example
    >>> env = gym.make("hyperloop_env/QuarterSuspension-v1", linear=True, observe="state")

    ## Version History
    * v1: the semi-active damper follows its command through a 10 Hz first-order lag (physical
      mode); episodes end at lift-off (gap ≥ 80 mm) and at |pitch| ≥ 2°, and too-fast speed
      profiles are refused; a termination costs ``termination_penalty`` per step left (the
      ``termination`` reward term); ``info["cost"]`` (soft limits) and
      ``info["damper_command_N"]``; steps and bump edges are integrated at the right instant;
      the roughness generator has the specified variance in every octave on the env's own
      tracks; ``preview_s`` adds guideway preview. v0 is retired (no release depended on it;
      models trained there are evaluated on v1 with a warning).
    * v0: initial release.
    """

    config_cls = QuarterConfig
    n_corners = QuarterConfig.n_corners

    # QuarterConfig's fields (see PodEnv.__init__)
    def __init__(
        self,
        *,
        actuators: Actuators = "physical",
        observe: Literal["sensors", "state"] = "sensors",
        scenario: Scenario = "roughness",
        speed_m_s: float = 150.0,
        speed_profile: SpeedProfile | None = None,
        control_dt_s: float = 0.005,
        substeps: int = 4,
        episode_s: float = 5.0,
        roughness_A_m: float = 1e-6,
        roughness_form: Literal["eq17", "eq16"] = "eq17",
        domain_randomization: float = 0.0,
        sensor_noise: SensorNoise | None = 1.0,
        sensor_delay_steps: int = 0,
        reward_weighting: Literal["none", "wk"] = "none",
        acc_ref_m_s2: float = 1.0,
        effort_weight: float = 0.01,
        travel_weight: float = 0.1,
        gap_weight: float = 0.1,
        damper_weight: float = 0.0,
        travel_limit_m: float = 0.04,
        min_gap_m: float = 0.005,
        max_gap_m: float | None = None,
        max_pitch_rad: float = 0.03490658503988659,
        termination_penalty: float = 50.0,
        cost_travel_m: float = 0.03,
        cost_gap_deviation_m: float = 0.02,
        preview_s: float = 0.0,
        preview_noise_m: float = 0.0,
        render_mode: Literal["rgb_array"] | None = None,
        quarter: QuarterParams | None = None,
        linear: bool = False,
        **unknown: Any,
    ):
        super().__init__(QuarterConfig.from_arguments(locals(), unknown))
