"""Batched simulation core shared by the single envs and the native vector envs.

A :class:`SuspensionCore` holds B pods (B = 1 for a single env): their states,
parameter rows, tracks, per-pod random generators and sensor-noise keys, and the
arrays the compiled task step writes into. The single env and the vector env both
drive it, so they run the same code and give the same trajectories for the same
seeds (the vector env's pod i is seeded with ``seed + i``, as SyncVectorEnv does).

The scenarios, the task configuration and the limits the arguments are checked against
are in :mod:`hyperloop_env.envs.limits` (re-exported here).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from gymnasium.utils import seeding

from hyperloop_env.envs import tasks
from hyperloop_env.envs.adaptive import AdaptiveKernel, default_mode, one_thread
from hyperloop_env.envs.limits import (
    ACCELERATION_RESERVE,
    GAP_RANGE_DECADES,
    MAX_EPISODE_STEPS,
    MAX_NUM_ENVS,
    MAX_PITCH_RAD,
    MAX_PREVIEW_NOISE_M,
    MAX_PREVIEW_STEPS,
    MAX_SENSOR_DELAY_STEPS,
    MAX_SENSOR_NOISE,
    MAX_STATE_BYTES,
    MAX_SUBSTEPS,
    MAX_TRACK_BYTES,
    MAX_TRACK_SAMPLES,
    MIN_GAP_MARGIN_M,
    RK4_STIFFNESS_LIMIT,
    SCENARIOS,
    TERMINATION_PENALTY,
    TRACK_DX_M,
    TaskConfig,
    check_actuators,
    check_rk4_step,
    check_scenario,
    check_scenario_speed,
    is_integer,
    is_number,
    make_speed_profile,
    max_acceleration_m_s2,
    max_gap_m,
)
from hyperloop_env.metrics.criteria import weighting_sos
from hyperloop_env.model import physics as ph
from hyperloop_env.model import track as trk
from hyperloop_env.model.params import ActuatorParams, QuarterParams, VehicleParams

#: the roughest track accepted: 100x the paper's A (an RMS height of several centimetres at 150 m/s)
MAX_ROUGHNESS_A_M = 1e-4


class SuspensionCore:
    """B quarter suspensions (``n_corners=1``) or 3-DOF pods (``n_corners=2``)."""

    def __init__(
        self,
        n_corners: int,
        batch: int,
        *,
        vehicle: VehicleParams | None = None,
        quarter: QuarterParams | None = None,
        actuators: str | ActuatorParams = "physical",
        observe: str = "sensors",
        linear: bool = False,
        scenario: str = "roughness",
        speed_m_s: float = 150.0,
        speed_profile=None,
        control_dt_s: float = 0.005,
        substeps: int = 4,
        episode_s: float = 5.0,
        roughness_A_m: float = 1e-6,
        roughness_form: str = "eq17",
        domain_randomization: float = 0.0,
        sensor_noise: float | None = 1.0,
        sensor_delay_steps: int = 0,
        task: TaskConfig | None = None,
        parallel: bool = False,
        preview_s: float = 0.0,
        preview_noise_m: float = 0.0,
    ):
        if n_corners not in (1, 2):
            raise ValueError(f"n_corners must be 1 or 2, got {n_corners}")
        if isinstance(actuators, str):
            if actuators not in ("ideal", "physical"):
                raise ValueError(f"actuators must be 'ideal' or 'physical', got {actuators!r}")
            actuators = ActuatorParams(mode=actuators)
        elif isinstance(actuators, dict):  # ActuatorParams fields (as a YAML config gives them)
            fields = {f.name for f in dataclasses.fields(ActuatorParams)}
            unknown = sorted(set(actuators) - fields)
            if unknown:
                raise ValueError(f"actuators: unknown ActuatorParams field(s) {unknown}; accepted: {sorted(fields)}")
            try:
                actuators = ActuatorParams(**actuators)
            except (TypeError, ValueError) as e:  # a field's value: say which argument it came from
                raise type(e)(f"actuators: {e}") from None
        if not isinstance(actuators, ActuatorParams):
            raise ValueError(f"actuators must be 'ideal', 'physical', ActuatorParams or a dict of its fields, "
                             f"got {actuators!r}")
        if observe not in ("sensors", "state"):
            raise ValueError(f"observe must be 'sensors' or 'state', got {observe!r}")
        if not isinstance(linear, (bool, np.bool_)):
            raise TypeError(f"linear must be True or False, got {linear!r}")
        if linear and n_corners == 2:
            raise ValueError("linear=True is only offered for QuarterSuspension (the LTI model of eq. 10)")
        check_scenario(scenario)
        for name, v in (("speed_m_s", speed_m_s), ("control_dt_s", control_dt_s), ("episode_s", episode_s),
                        ("roughness_A_m", roughness_A_m), ("domain_randomization", domain_randomization)):
            if not is_number(v):
                raise ValueError(f"{name} must be a number, got {v!r}")
        if not (math.isfinite(roughness_A_m) and 0 <= roughness_A_m <= MAX_ROUGHNESS_A_M):
            raise ValueError(f"roughness_A_m must be a finite number in [0, {MAX_ROUGHNESS_A_M:g}] m (0: a smooth track; "
                             f"the paper's 1e-6; above {MAX_ROUGHNESS_A_M:g} the track's RMS height exceeds the "
                             f"air gap), got {roughness_A_m!r}")
        if not (speed_m_s > 0 and math.isfinite(speed_m_s)):
            raise ValueError(f"speed_m_s must be a positive finite speed [m/s], got {speed_m_s!r}")
        if not (control_dt_s > 0 and math.isfinite(control_dt_s)):
            raise ValueError(f"control_dt_s must be > 0, got {control_dt_s!r}")
        if not (is_integer(substeps) and substeps >= 1):
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        if substeps > MAX_SUBSTEPS:
            raise ValueError(f"substeps = {substeps} is above the limit of {MAX_SUBSTEPS:,} RK4 substeps per control "
                             "step (each control step would take seconds); a longer control_dt_s needs more only "
                             "where the damper mode is stiff")
        if not (episode_s > 0 and math.isfinite(episode_s)):
            raise ValueError(f"episode_s must be > 0, got {episode_s!r}")
        with np.errstate(over="ignore"):
            n_steps = episode_s / control_dt_s
        if not (n_steps <= MAX_EPISODE_STEPS):
            raise ValueError(f"episode_s / control_dt_s = {n_steps:.3g} control steps per episode, "
                             f"above the limit of {MAX_EPISODE_STEPS:,} (an evaluation keeps every step's signals)")
        if not round(n_steps) >= 1:
            raise ValueError(f"episode_s = {episode_s!r} s is shorter than one control step (control_dt_s = "
                             f"{control_dt_s!r} s): an episode has at least one step")
        if not (0.0 <= domain_randomization < 1.0):
            raise ValueError(f"domain_randomization must be in [0, 1), got {domain_randomization!r}")
        if not (is_integer(sensor_delay_steps) and sensor_delay_steps >= 0):
            raise ValueError(f"sensor_delay_steps must be an integer >= 0, got {sensor_delay_steps!r}")
        if sensor_delay_steps > MAX_SENSOR_DELAY_STEPS:
            raise ValueError(f"sensor_delay_steps = {sensor_delay_steps} is above the limit of "
                             f"{MAX_SENSOR_DELAY_STEPS} control steps (the delay line holds that many readings per "
                             "pod; refused before allocating)")
        if not (is_integer(batch) and batch >= 1):
            raise ValueError(f"num_envs must be an integer >= 1, got {batch!r}")
        if roughness_form not in ("eq17", "eq16"):
            raise ValueError(f"roughness_form must be 'eq17' or 'eq16', got {roughness_form!r}")
        self.n_corners = n_corners
        self.batch = batch
        self.vehicle = vehicle or VehicleParams()
        self.quarter = quarter or QuarterParams()
        if not isinstance(self.vehicle, VehicleParams):
            raise ValueError(f"vehicle must be VehicleParams, got {vehicle!r}")
        if not isinstance(self.quarter, QuarterParams):
            raise ValueError(f"quarter must be QuarterParams, got {quarter!r}")
        check_actuators(actuators)
        check_rk4_step(control_dt_s, substeps, n_corners, self.vehicle, self.quarter, actuators, domain_randomization)
        self.actuators = actuators
        self.observe = observe
        self.linear = linear
        self.scenario = scenario
        self.control_dt_s = float(control_dt_s)
        self.substeps = int(substeps)
        self.episode_s = float(episode_s)
        self.max_steps = int(round(episode_s / control_dt_s))
        self.roughness_A_m = float(roughness_A_m)
        self.roughness_form = roughness_form
        self.domain_randomization = float(domain_randomization)
        self.task = task or TaskConfig()
        self.parallel = parallel
        # the gap limits against the corner's equilibrium gap, before the speed profile's acceleration limit
        # (which depends on max_gap_m and would otherwise blame the profile for an impossible max_gap_m)
        corner = self.vehicle.corner_params if n_corners == 2 else self.quarter
        h0 = corner.equilibrium_gap_m
        self.max_gap_m = self.task.max_gap_m if self.task.max_gap_m is not None else max_gap_m(corner)
        if not self.max_gap_m > h0:
            raise ValueError(f"max_gap_m = {self.max_gap_m} must exceed the equilibrium gap h0 = "
                             f"{h0:.4g} m")
        if not self.task.min_gap_m <= h0 - MIN_GAP_MARGIN_M:
            raise ValueError(f"min_gap_m = {self.task.min_gap_m} m is at or above the equilibrium air gap h0 = "
                             f"{h0:.4g} m (less {MIN_GAP_MARGIN_M:g} m, as h0 − min_gap_m divides the gap term): every "
                             "episode would end in contact at its first step; choose a minimum gap below h0")
        self._profile, self.speed0 = make_speed_profile(speed_m_s, speed_profile)
        check_scenario_speed(scenario, self.speed0)
        if speed_profile is None:
            vmax, amax = self.speed0, 0.0
        else:
            samples = [self._profile(float(t)) for t in np.linspace(0, self.episode_s, 400)]
            vmax = max(v for v, _ in samples)
            amax = max(abs(a) for _, a in samples)
            if not callable(speed_profile):
                times, speeds = (np.asarray(a, dtype=float) for a in speed_profile)
                vmax = float(np.max(speeds))
                inside = times[:-1] < self.episode_s
                # before its first point the profile follows its first segment back to t = 0 (make_speed_profile):
                # that segment drives the episode's start, however late the profile begins
                inside[0] = True
                amax = float(np.max(np.abs(np.diff(speeds) / np.diff(times))[inside], initial=0.0))
        if n_corners == 2:
            self.max_acceleration_m_s2 = max_acceleration_m_s2(self.vehicle, corner, self.max_gap_m,
                                                               self.task.max_pitch_rad)
            if amax > self.max_acceleration_m_s2 * (1.0 + 1e-9):
                raise ValueError(
                    f"speed_profile accelerates or brakes at up to {amax:.3g} m/s², beyond the pod's limit of "
                    f"{self.max_acceleration_m_s2:.3g} m/s² (thrust H = {self.vehicle.drag_lever_arm_m} m below the "
                    f"centre of mass pitches the pod until a gap leaves its range; docs/model.md, Episode end)")
        else:
            self.max_acceleration_m_s2 = math.inf
        self.track_length_m = vmax * self.episode_s * 1.1 + 30.0
        # (an infinite length, from a speed near the float range, is refused below without rounding it)
        n_grid = int(math.ceil(self.track_length_m / TRACK_DX_M)) + 4 if math.isfinite(self.track_length_m) \
            else math.inf
        if n_grid > MAX_TRACK_SAMPLES or batch * n_grid * 4 > MAX_TRACK_BYTES:
            raise ValueError(
                f"the track for {vmax:.4g} m/s ({'speed_profile' if speed_profile is not None else 'speed_m_s'}) "
                f"over episode_s = {self.episode_s:.4g} s is {self.track_length_m:.4g} m: "
                f"num_envs = {batch} x {n_grid:.4g} samples at {TRACK_DX_M} m, above the limit of "
                f"{MAX_TRACK_SAMPLES:,} samples per pod and {MAX_TRACK_BYTES / 2**30:.0f} GiB in all; shorten "
                "episode_s, lower the speed or use fewer envs (refused before allocating)")
        if batch > MAX_NUM_ENVS:
            raise ValueError(f"num_envs = {batch:,} is above the limit of {MAX_NUM_ENVS:,} pods in one vector env "
                             "(refused before allocating)")

        state_obs = observe == "state"
        self.n_obs = tasks.n_obs(n_corners, state_obs)  # what the kernel observes (sensors or state)
        for name, v in (("preview_s", preview_s), ("preview_noise_m", preview_noise_m)):
            if not is_number(v) or not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if preview_noise_m > MAX_PREVIEW_NOISE_M:
            raise ValueError(f"preview_noise_m = {preview_noise_m!r} is above the limit of {MAX_PREVIEW_NOISE_M:g} m "
                             "(a survey error larger than the air gap; the survey map is float32)")
        with np.errstate(over="ignore"):
            ahead = preview_s / control_dt_s
        preview_steps = int(round(ahead)) if math.isfinite(ahead) else math.inf
        if preview_steps > MAX_PREVIEW_STEPS:
            raise ValueError(f"preview_s = {preview_s} s is {preview_steps} control steps ahead, above the limit "
                             f"of {MAX_PREVIEW_STEPS}")
        self.preview_steps = int(preview_steps)
        if preview_s > 0 and self.preview_steps == 0:
            raise ValueError(f"preview_s = {preview_s} s is shorter than one control step ({control_dt_s} s)")
        self.preview_noise_m = float(preview_noise_m)
        # the env's observation: the kernel's, then the guideway preview (per corner, n steps ahead)
        self.n_obs_env = self.n_obs + self.preview_steps * n_corners
        self.n_act = 2 * n_corners
        self.n_state = 12 if n_corners == 2 else 5
        try:
            self.nominal_params = self._param_row(1.0, 1.0, 1.0)
        except ValueError as e:  # ActuatorParams.check_passive_inside: say which argument it came from
            if not str(e).startswith("ActuatorParams"):
                raise
            raise ValueError(f"actuators: {e}") from None

        # sensor noise std per observation channel (state observations are exact)
        if sensor_noise is None:
            sensor_noise = 0.0
        # a number or an array of numbers (no bools or strings), at most MAX_SENSOR_NOISE, whatever ``observe``
        try:
            noise_ndim = np.ndim(sensor_noise)
        except ValueError:  # a ragged nest of sequences
            noise_ndim = -1
        if noise_ndim == 0:
            numeric_0d = isinstance(sensor_noise, np.ndarray) and sensor_noise.dtype.kind in "iuf"
            if not (is_number(sensor_noise) or numeric_0d):
                raise TypeError(f"sensor_noise must be a number (a scale) or a sequence of standard deviations, got "
                                f"{sensor_noise!r}")
            noise_max = float(sensor_noise)
            if not (math.isfinite(noise_max) and noise_max >= 0):  # refused whatever ``observe`` says
                raise ValueError(f"sensor_noise must be >= 0, got {sensor_noise!r}")
        else:
            std = np.asarray(sensor_noise if noise_ndim > 0 else None)
            if std.dtype.kind not in "iuf":
                raise TypeError(f"sensor_noise must be a number (a scale) or a sequence of standard deviations, got "
                                f"{sensor_noise!r}")
            std = std.astype(float)
            if np.any(std < 0) or not np.all(np.isfinite(std)):
                raise ValueError(f"sensor_noise must be a scale >= 0 or {self.n_obs} standard deviations >= 0")
            noise_max = float(np.max(std, initial=0.0))
        if noise_max > MAX_SENSOR_NOISE:
            raise ValueError(f"sensor_noise = {noise_max:g} is above the limit of {MAX_SENSOR_NOISE:g} (as a scale on "
                             "the default stds or as a std in SI units): the float32 observations would overflow")
        base = np.array(tasks.sensor_noise_defaults(n_corners))
        if state_obs:
            self.noise_std = np.zeros(self.n_obs)
        elif noise_ndim == 0:
            if not (math.isfinite(float(sensor_noise)) and float(sensor_noise) >= 0):
                raise ValueError(f"sensor_noise must be >= 0, got {sensor_noise!r}")
            self.noise_std = base * float(sensor_noise)
        else:
            if std.shape != (self.n_obs,) or np.any(std < 0) or not np.all(np.isfinite(std)):
                raise ValueError(f"sensor_noise must be a scale >= 0 or {self.n_obs} standard deviations >= 0")
            self.noise_std = std
        self._noisy = bool(np.any(self.noise_std > 0))

        # task vector and optional Wk filter for the comfort term
        t = np.zeros(tasks.N_TASK)
        t[tasks.T_ACC_REF] = self.task.acc_ref_m_s2
        t[tasks.T_W_EFFORT] = self.task.effort_weight
        t[tasks.T_W_TRAVEL] = self.task.travel_weight
        t[tasks.T_W_GAP] = self.task.gap_weight
        t[tasks.T_W_DAMPER] = self.task.damper_weight
        t[tasks.T_TRAVEL_LIMIT] = self.task.travel_limit_m
        t[tasks.T_MIN_GAP] = self.task.min_gap_m
        t[tasks.T_MAX_GAP] = self.max_gap_m
        t[tasks.T_MAX_PITCH] = self.task.max_pitch_rad
        t[tasks.T_TERM_PENALTY] = self.task.termination_penalty
        t[tasks.T_MAX_STEPS] = float(self.max_steps)
        t[tasks.T_COST_TRAVEL] = self.task.cost_travel_m
        t[tasks.T_COST_GAP] = self.task.cost_gap_deviation_m
        t[tasks.T_STATE_OBS] = 1.0 if state_obs else 0.0
        t[tasks.T_NOISY] = 1.0 if self._noisy else 0.0
        t[tasks.T_VEL_DECAY] = math.exp(-self.control_dt_s / tasks.VELOCITY_ESTIMATE_TAU_S)
        if self.task.weighting == "wk":
            t[tasks.T_USE_WK] = 1.0
            self.sos = np.ascontiguousarray(weighting_sos("wk", 1.0 / self.control_dt_s), dtype=float)
        else:
            self.sos = tasks.identity_sos()
        self.task_vec = t

        B = batch
        self.layout = lay = tasks.make_layout(n_corners, self.n_state, ph.n_signals(n_corners), self.n_obs,
                                              self.sos.shape[0], sensor_delay_steps, trk.MAX_FEATURES, state_obs)
        width = int(lay[tasks.L_WIDTH])
        if B * width * 8 > MAX_STATE_BYTES:
            raise ValueError(f"num_envs = {B:,} pods x {width:,} floats of state each (sensor_delay_steps = "
                             f"{sensor_delay_steps}: a delay line of {sensor_delay_steps + 1} readings) is "
                             f"{B * width * 8 / 2**30:.3g} GiB, above the limit of {MAX_STATE_BYTES / 2**30:.0f} GiB; "
                             "use fewer envs or a shorter delay (refused before allocating)")
        self.fb = np.zeros((B, width))  # packed per-pod floats, see tasks.make_layout
        self._bind_views()
        self.params[:] = self.nominal_params
        self.task_rows[:] = t
        self.sos_rows[:] = self.sos.ravel()
        self.noise_std_rows[:] = self.noise_std
        self.vref[:] = self.speed0
        self._arange = np.arange(B)
        # float32 track samples: 1024 pods x 5 s at 150 m/s is 14 MB instead of 28 (memory target);
        # roughness of ~1e-3 m stored to 1e-10 m is far below anything the physics resolves
        self.grids = np.zeros((B, n_grid), dtype=np.float32)
        # the survey error of the preview, on its own grid (x from 0 at TRACK_DX_M); (B, 2) zeros without it
        self.survey_noise = np.zeros((B, n_grid if self.preview_noise_m > 0 else 2), dtype=np.float32)
        self.dxs[:] = 1.0
        self.tracks: list = [None] * B  # kept for a single env only (memory)
        self.rngs: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(B)]
        if n_corners == 2:
            pair = (tasks.pod_task_step_parallel, tasks.pod_task_step_serial)
            pair_out = (tasks.pod_task_step_out_parallel, tasks.pod_task_step_out_serial)
        else:
            pair = (tasks.quarter_task_step_parallel, tasks.quarter_task_step_serial)
            pair_out = (tasks.quarter_task_step_out_parallel, tasks.quarter_task_step_out_serial)
        self._step_one = pair[1]  # one pod (resets): no thread launch
        self._step_out_one = pair_out[1]
        # parallel=True (the vector env): serial or parallel chosen by measured step time, so a
        # busy machine does not stall the OpenMP threads (see hyperloop_env.envs.adaptive)
        self._step_fn = AdaptiveKernel(pair[0], one_thread(pair[0]), mode=default_mode()) if parallel else pair[1]
        # the vector env's step: the task step with its outputs gathered in the same pass (advance_gather)
        self._step_out_fn = AdaptiveKernel(pair_out[0], one_thread(pair_out[0]), mode=default_mode()) if parallel \
            else pair_out[1]
        self._bind_views()

    def _bind_views(self):
        """Named views into the packed buffer (rebuilt after unpickling, where views become copies)."""
        lay = self.layout
        B = self.batch
        fb = self.fb

        def cols(k, n=None, shape=None):
            o = int(lay[k])
            if n is None:
                return fb[:, o]
            v = fb[:, o : o + n]
            if shape is not None:
                v = v.reshape((B,) + shape)
                assert np.shares_memory(v, fb)
            return v

        self.states = cols(tasks.L_STATE, self.n_state)
        if self.n_corners == 2:
            self.vref, self.dvref = cols(tasks.L_A), cols(tasks.L_B)
            if not hasattr(self, "pos"):
                self.pos = np.zeros(B)  # unused: the pod's position is a state
        else:
            self.pos, self.vref = cols(tasks.L_A), cols(tasks.L_B)
            if not hasattr(self, "dvref"):
                self.dvref = np.zeros(B)
        no, D1 = int(lay[tasks.L_NOBS]), int(lay[tasks.L_D1])
        self.sig = cols(tasks.L_SIG, ph.n_signals(self.n_corners))
        self.raw = cols(tasks.L_RAW, no)
        self.reward = cols(tasks.L_REWARD)
        self.terms = cols(tasks.L_TERMS, len(tasks.REWARD_TERMS))
        self.cost = cols(tasks.L_COST)
        self.x0s = cols(tasks.L_X0)
        self.dxs = cols(tasks.L_DX)
        self.actions = cols(tasks.L_ACT, self.n_act)
        self.params = cols(tasks.L_PARAMS, ph.N_PARAMS)
        self.feats = cols(tasks.L_FEATS, 4 * trk.MAX_FEATURES, (trk.MAX_FEATURES, 4))
        self.task_rows = cols(tasks.L_TASK, tasks.N_TASK)
        n_sec = int(lay[tasks.L_NSEC])
        self.sos_rows = cols(tasks.L_SOS, 6 * n_sec)
        self.wk = cols(tasks.L_WK, 2 * n_sec * self.n_corners)
        # counters are stored as floats in the row (exact below 2**53)
        self.steps = cols(tasks.L_STEPS)  # steps since reset (delay ring)
        self.status = cols(tasks.L_STATUS)  # termination code (tasks.TERMINATION_REASONS)
        self.elapsed = cols(tasks.L_ELAPSED)
        self.time_s = cols(tasks.L_TIME)
        self.hist = cols(tasks.L_HIST, D1 * no, (D1, no))
        self.noise_std_rows = cols(tasks.L_NSTD, no)
        self.noise_key = cols(tasks.L_KEY, 2)  # 64-bit key of the pod's noise, as two 32-bit halves
        self.noise_count = cols(tasks.L_NCOUNT)  # noise draws since reset
        self.velocity_estimate = cols(tasks.L_EST, self.n_corners)  # leaky integrators of the body accelerometers
        self.obs = cols(tasks.L_OBS, no)  # float64 here; the envs hand out float32 copies
        if hasattr(self, "_step_fn"):
            # the compiled call's arguments, prebuilt: attribute lookups cost as much as the physics
            self._args = (fb, lay, self.grids, self.control_dt_s, self.substeps)

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._bind_views()

    # ------------------------------------------------------------------ helpers
    def _param_row(self, f_mp, f_ms, f_ll):
        if self.n_corners == 2:
            # the body mass varies, the suspension mounts stay where they are (L pinned)
            v = dataclasses.replace(self.vehicle, corner=self.vehicle.corner.scaled(f_mp, 1.0, f_ll),
                                    body_mass_kg=self.vehicle.body_mass_kg * f_ms,
                                    suspension_spacing_m=self.vehicle.spacing_m)
            return ph.pod_param_vector(v, self.actuators)
        return ph.quarter_param_vector(self.quarter.scaled(f_mp, f_ms, f_ll), self.actuators, linear=self.linear)

    def make_track(self, scenario: str, rng: np.random.Generator) -> trk.TrackProfile:
        """The track of ``scenario`` for one episode, drawn from ``rng``."""
        check_scenario(scenario)
        length = self.track_length_m
        v = self.speed0
        if scenario == "roughness":
            return trk.roughness(rng, length, roughness_A_m=self.roughness_A_m, speed_m_s=v, form=self.roughness_form)
        if scenario == "bump_5mm":
            return trk.bump(5e-3, 15.0, 15.0)
        if scenario == "step_1mm":
            return trk.step(1e-3, 15.0)
        if scenario == "white_noise_1mm":
            return trk.white_noise(rng, length, peak_m=1e-3, speed_m_s=v)
        return trk.sines([2e-3, 1e-3], [0.05, 9.0], speed_m_s=v)

    def set_track(self, i: int, track: trk.TrackProfile):
        if not isinstance(track, trk.TrackProfile):
            raise ValueError(f"track must be a hyperloop_env.model.track.TrackProfile, got {type(track).__name__}")
        n = track.grid.size
        if n > self.grids.shape[1]:
            raise ValueError(f"track grid has {n} samples; at most {self.grids.shape[1]} fit this env")
        self.grids[i, :n] = track.grid
        self.grids[i, n:] = track.grid[-1]
        self.x0s[i] = track.x0_m
        self.dxs[i] = track.dx_m
        self.feats[i] = track.features
        if self.batch == 1:  # a vector env does not keep 1024 profile copies (memory)
            self.tracks[i] = track

    def seed(self, i: int, seed):
        self.rngs[i] = seeding.np_random(seed)[0]

    def _seed_noise(self, i):
        """A new noise key for pod i from its generator (the kernel draws the noise, see tasks._sensor_noise)."""
        if self._noisy:
            hi, lo = self.rngs[i].integers(0, 2**32, size=2)
            self.noise_key[i] = (float(hi), float(lo))
        self.noise_count[i] = 0.0

    # ------------------------------------------------------------------ API
    def apply_reset_options(self, options: dict | None):
        """Validate ``reset(options=...)``; a new scenario becomes the default for later resets.

        Returns ``(scenario, track)`` for :meth:`reset_one`. ``options={"tracks": [...]}`` gives each pod
        its own profile (a sequence of ``batch`` TrackProfiles, pod i the i-th; e.g. one excitation
        frequency per pod, :mod:`hyperloop_env.analysis`); ``track`` is then that tuple.
        """
        if options is None:
            return None, None
        if not isinstance(options, dict):
            raise TypeError(f"reset(options=...) must be a dict such as {{'scenario': 'bump_5mm'}} or None, "
                            f"got {type(options).__name__} {options!r}")
        if not options:
            return None, None
        unknown = sorted(set(options) - {"scenario", "track", "tracks"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; accepted: ['scenario', 'track', 'tracks']")
        scenario = options.get("scenario")
        if scenario is not None:
            check_scenario(scenario)
            check_scenario_speed(scenario, self.speed0)
        track = options.get("track")
        if track is not None and not isinstance(track, trk.TrackProfile):
            raise TypeError(f"reset(options={{'track': ...}}) must be a hyperloop_env.model.track.TrackProfile, "
                            f"got {type(track).__name__}")
        tracks = options.get("tracks")
        if tracks is not None:
            if track is not None:
                raise ValueError("reset(options=...): give 'track' (one profile for every pod) or 'tracks' (one per "
                                 "pod), not both")
            if isinstance(tracks, (str, bytes)) or not hasattr(tracks, "__len__") or len(tracks) != self.batch:
                raise ValueError(f"reset(options={{'tracks': ...}}) must be a sequence of {self.batch} TrackProfiles "
                                 f"(one per pod), got {type(tracks).__name__}"
                                 + (f" of length {len(tracks)}" if hasattr(tracks, "__len__") else ""))
            bad = [i for i, t in enumerate(tracks) if not isinstance(t, trk.TrackProfile)]
            if bad:
                raise TypeError(f"reset(options={{'tracks': ...}}): entry {bad[0]} is a {type(tracks[bad[0]]).__name__}, "
                                "not a hyperloop_env.model.track.TrackProfile")
            track = tuple(tracks)
        if scenario is not None:
            self.scenario = scenario
        return scenario, track

    def reset_one(self, i: int, scenario: str | None = None, track: trk.TrackProfile | None = None):
        """Reset pod ``i``: new parameters (domain randomisation), new track, equilibrium state.

        ``track``: a profile, or a tuple of one per pod (:meth:`apply_reset_options`' ``tracks``), of which
        pod ``i`` takes the i-th.
        """
        if isinstance(track, tuple):
            track = track[i]
        rng = self.rngs[i]
        if self.domain_randomization > 0:
            f = 1.0 + rng.uniform(-self.domain_randomization, self.domain_randomization, size=3)
            self.params[i] = self._param_row(*f)
        else:
            self.params[i] = self.nominal_params
        if track is None:
            track = self.make_track(scenario or self.scenario, rng)
        self.set_track(i, track)
        self.states[i] = 0.0
        self.time_s[i] = 0.0
        self.elapsed[i] = 0
        self.pos[i] = 0.0
        if self._profile is None:
            self.vref[i], self.dvref[i] = self.speed0, 0.0
        else:
            self.vref[i], self.dvref[i] = self._profile(0.0)
        if self.n_corners == 2:
            self.states[i, 1] = self.vref[i]
        # observation of the initial state: a zero-length step with a zero action computes the signals
        # (and writes the first reading into delay slot 0; its reward and Wk filter update are discarded below)
        self.actions[i] = 0.0
        self.sig[i] = 0.0  # the dampers' lag states (realised commands) start at the passive 0
        self._seed_noise(i)
        self.steps[i] = 0
        self.velocity_estimate[i] = 0.0
        self._step_one(self.fb[i : i + 1], self.layout, self.grids[i : i + 1], 0.0, self.substeps)
        self.hist[i, :, :] = self.hist[i, 0]  # the first (noisy) reading, in slot 0, fills the delay line
        self.obs[i] = self.hist[i, 0]
        self.steps[i] = 0
        self.wk[i] = 0.0
        self.reward[i] = 0.0
        self.terms[i] = 0.0
        self.cost[i] = 0.0
        self.status[i] = 0
        if self.preview_noise_m > 0:  # drawn last: without survey noise every other draw is unchanged
            self.survey_noise[i] = rng.normal(0.0, self.preview_noise_m, self.survey_noise.shape[1])

    def step(self) -> bool:
        """Advance every pod by one control step, using ``self.actions``.

        Returns False if a pod's action was not finite (that pod is then left as it was).
        """
        self.advance()
        if self.batch == 1 and self._profile is None:  # single-env fast path
            return self.status[0] >= 0
        if self.status.min() < 0:
            return False
        self.update_speed_reference()
        return True

    def advance(self):
        """The compiled task step over all pods (pods with NaN actions are left alone).

        Serial in a process forked after GNU OpenMP started (see ``physics.PARALLEL_OK``).
        """
        (self._step_fn if ph.PARALLEL_OK else self._step_one)(*self._args)

    def advance_gather(self, sig_cols: np.ndarray, max_steps: int, out: np.ndarray, obs32: np.ndarray,
                       terminated: np.ndarray, truncated: np.ndarray) -> None:
        """:meth:`advance`, with every pod's outputs written as :func:`tasks.gather_outputs` writes them, in
        the same pass (the vector env's step; the preview is not filled)."""
        fn = self._step_out_fn if ph.PARALLEL_OK else self._step_out_one
        fn(*self._args, sig_cols, max_steps, out, obs32, terminated, truncated)

    def fill_preview(self, obs32: np.ndarray, idx: np.ndarray | None = None) -> None:
        """Write the guideway preview of pods ``idx`` (default all) into ``obs32[:, n_obs:]``."""
        if self.preview_steps == 0:
            return
        idx = self._arange if idx is None else idx
        half = 0.5 * float(self.vehicle.spacing_m) if self.n_corners == 2 else 0.0
        tasks.preview_heights(self.fb, self.layout, self.grids, self.survey_noise, TRACK_DX_M, idx,
                              self.preview_steps, self.control_dt_s, self.n_corners == 2, half, obs32, self.n_obs)

    def preview_labels(self) -> list[tuple[str, str]]:
        """Names and units of the preview observations (after the kernel's)."""
        corners = ["front", "rear"] if self.n_corners == 2 else [""]
        dt_ms = self.control_dt_s * 1e3
        return [(f"track_ahead_{k * dt_ms:g}ms" + (f"_{c}" if c else ""), "m")
                for c in corners for k in range(1, self.preview_steps + 1)]

    def episode_steps(self, max_episode_steps=None) -> int:
        """Steps per episode: ``episode_s`` (what the track is sized for), or a shorter time limit.

        A longer ``max_episode_steps`` does not extend the episode: the pod would run off the
        end of its track (``gym.make(id, episode_s=2.0)`` keeps the registered 1000-step limit).
        """
        return self.max_steps if max_episode_steps is None else min(int(max_episode_steps), self.max_steps)

    def update_speed_reference(self):
        """After a step: each pod's speed reference at its new time (speed profiles only)."""
        if self._profile is not None:
            for i in range(self.batch):
                self.vref[i], self.dvref[i] = self._profile(float(self.time_s[i]))
