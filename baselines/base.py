"""The controllers' base: what they read from an env, SB3's ``predict`` protocol, the helpers they share.

:class:`EnvSpec` and :func:`env_spec` (what a controller reads from an env), :class:`Controller`
(the ``predict`` protocol), the zero action and the per-corner LTI filter (:class:`LinearController`),
and the helpers the controllers share (:func:`find_core`, :func:`measurement_matrix`, the option checks).

See :mod:`baselines.controllers` for the controllers and :func:`~baselines.controllers.make_controller`
(which re-exports the controller classes and :func:`env_spec` from here).
"""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np

from hyperloop_env.envs import tasks
from hyperloop_env.envs.core import SuspensionCore
from hyperloop_env.model.params import ActuatorParams, QuarterParams, VehicleParams

from . import design

__all__ = [
    "EnvSpec",
    "env_spec",
    "Controller",
    "PassiveController",
    "LinearController",
    "DiscreteRealisation",
    "DEFAULT_LEAK_RAD_S",
    "find_core",
    "measurement_matrix",
    "check_method",
    "check_positive",
]

#: corner of the leaky integrators that turn the body accelerometer into velocity (sensor mode)
DEFAULT_LEAK_RAD_S = 1.0


# ---------------------------------------------------------------------------
# What a controller needs to know about the env


@dataclasses.dataclass(frozen=True, eq=False)
class EnvSpec:
    """What the controllers read from an env (copied; no reference to the env is kept)."""

    n_corners: int
    n_obs: int
    n_act: int
    observe: str
    control_dt_s: float
    actuators: ActuatorParams
    corner: QuarterParams
    """The corner as a quarter suspension (the pod's corner carries m/2 of the body)."""
    vehicle: VehicleParams | None
    linear: bool
    observation_labels: tuple
    task: object
    substeps: int = 4
    """RK4 substeps per control step of the env (its discrete dynamics, for ``lqr`` with ``cost="reward"``)."""
    noise_std: np.ndarray | None = None
    """The sensor noise standard deviation of each observation (zeros with ``observe="state"``)."""
    sensor_delay_steps: int = 0
    """Sensor delay [control steps]."""
    speed_m_s: float = 150.0
    """The speed reference at the start [m/s]."""
    roughness_A_m: float = 1e-6
    """Roughness level A of the track PSD [m]."""
    roughness_form: str = "eq17"

    @property
    def force_limit_N(self) -> float:
        return self.actuators.force_limit_N

    @property
    def damper_force_range_N(self) -> float:
        return self.actuators.damper_force_range_N

    def block_indices(self) -> np.ndarray:
        """Observation indices of each corner's block, shape (n_corners, block length)."""
        names = [n for n, _ in self.observation_labels]
        block = design.STATE_BLOCK if self.observe == "state" else design.SENSOR_BLOCK
        suffixes = ["_front", "_rear"] if self.n_corners == 2 else [""]
        return np.array([[names.index(b + s) for b in block] for s in suffixes], dtype=np.int64)


def find_core(env, depth=0):
    """The SuspensionCore behind a single env, a vector env or an SB3 VecEnv (None if there is none)."""
    if depth > 16:
        return None
    if isinstance(env, SuspensionCore):
        return env
    core = getattr(env, "core", None)
    if isinstance(core, SuspensionCore):
        return core
    try:
        u = env.unwrapped
    except Exception:  # noqa: BLE001 - some VecEnvs raise on unknown attributes
        u = None
    if u is not None and u is not env:
        core = find_core(u, depth + 1)
        if core is not None:
            return core
    for attr in ("venv", "env"):  # SB3 VecEnvWrapper / our SB3 adapter, gymnasium wrappers
        inner = getattr(env, attr, None)
        if inner is not None and inner is not env:
            core = find_core(inner, depth + 1)
            if core is not None:
                return core
    envs = getattr(env, "envs", None)  # DummyVecEnv, SyncVectorEnv
    if isinstance(envs, (list, tuple)) and envs:
        return find_core(envs[0], depth + 1)
    get_attr = getattr(env, "get_attr", None)  # SubprocVecEnv
    if callable(get_attr):
        try:
            core = get_attr("core", indices=[0])[0]
        except Exception:  # noqa: BLE001
            core = None
        if isinstance(core, SuspensionCore):
            return core
    return None


def env_spec(env) -> EnvSpec:
    """Read an :class:`EnvSpec` from a hyperloop_env env (single, wrapped, native vector or SB3 VecEnv)."""
    core = find_core(env)
    if core is None:
        raise ValueError(
            f"cannot find a hyperloop_env simulation core in {type(env).__name__}: pass an env made with "
            "gym.make('hyperloop_env/...'), gym.make_vec(..., vectorization_mode='vector_entry_point') or an SB3 "
            "VecEnv over them"
        )
    corner = core.vehicle.corner_params if core.n_corners == 2 else core.quarter
    return EnvSpec(
        n_corners=int(core.n_corners),
        n_obs=int(core.n_obs),
        n_act=int(core.n_act),
        observe=str(core.observe),
        control_dt_s=float(core.control_dt_s),
        actuators=core.actuators,
        corner=corner,
        vehicle=core.vehicle if core.n_corners == 2 else None,
        linear=bool(core.linear),
        observation_labels=tuple(tasks.observation_labels(core.n_corners, core.observe == "state")),
        task=core.task,
        substeps=int(core.substeps),
        noise_std=np.array(core.noise_std, dtype=float),
        sensor_delay_steps=int(core.layout[tasks.L_D1]) - 1,
        speed_m_s=float(core.speed0),
        roughness_A_m=float(core.roughness_A_m),
        roughness_form=str(core.roughness_form),
    )


# ---------------------------------------------------------------------------
# A controller's discrete-time realisation (for export and linear analysis)


@dataclasses.dataclass(frozen=True, eq=False)
class DiscreteRealisation:
    """A controller as a discrete-time linear system with a saturated output, the same for every corner.

    Per env and corner ``c``, at each control step (every ``control_dt_s``)::

        m        = S · obs[block_indices[c]]        the measurements (S: measurement_matrix)
        x        = X0 · m    at an episode's first observation (X0: ``initial``), else the carried state
        u        = C x + D m                         the action before clipping [action units, −1 … 1]
        action   = clip(u, −1, 1)
        x_next   = A x + B m + F · action            (F ≠ 0 where the clipped action is fed back)

    The env's action is the corners' actions one after the other (``[F_cmd/F_max, u_d/F_d]``
    per corner). Where :meth:`Controller.discrete_realisation` returns one, it reproduces the
    controller's ``predict`` exactly (up to float rounding); ``exact`` is False where it is the
    linear part of a controller with a further nonlinearity (``lqg`` with the physical damper's
    projection, see :class:`baselines.lqg.LQGController`).

    :meth:`linear_system` drops the clip (small signals): the LTI filter from the observation
    block to the action, for frequency responses and margins.
    """

    A: np.ndarray
    """(n_x, n_x)"""
    B: np.ndarray
    """(n_x, n_m)"""
    C: np.ndarray
    """(2, n_x) [action units]"""
    D: np.ndarray
    """(2, n_m) [action units]"""
    F: np.ndarray
    """(n_x, 2): how the clipped action enters the next state"""
    initial: np.ndarray
    """(n_x, n_m): the state at an episode's start from its first measurement (zeros: the filter at rest)"""
    measurement_matrix: np.ndarray
    """(n_m, n_b): S, from a corner's observation block to the measurements"""
    block_indices: np.ndarray
    """(n_corners, n_b): the observation indices of each corner's block"""
    control_dt_s: float
    measurement_names: tuple = ()
    exact: bool = True

    @property
    def n_states(self) -> int:
        return int(self.A.shape[0])

    def linear_system(self) -> control.StateSpace:
        """One corner without the clip: a discrete ``control.StateSpace`` from the observation block
        (``block_indices`` order) to the action [action units] at ``control_dt_s``."""
        S = self.measurement_matrix
        A = self.A + self.F @ self.C
        B = (self.B + self.F @ self.D) @ S
        return control.ss(A, B, self.C, self.D @ S, self.control_dt_s)


# ---------------------------------------------------------------------------
# Controllers


class Controller:
    """Base class: SB3's ``predict`` protocol over a per-env controller state.

    Subclasses implement ``_compute(obs (N, n_obs) float64, starts (N,) bool) -> actions (N, n_act)``.
    """

    name = "controller"
    OPTION_NAMES: tuple = ()
    options: dict = {}

    def __init__(self, spec: EnvSpec):
        self.spec = spec
        self.observe = spec.observe
        self.n_obs = spec.n_obs
        self.n_act = spec.n_act
        self.control_dt_s = spec.control_dt_s
        self._batch: int | None = None

    def __repr__(self):
        opts = ", ".join(f"{k}={v!r}" for k, v in self.options.items())
        return f"{type(self).__name__}({opts}{', ' if opts else ''}observe={self.observe!r})"

    # -- SB3 protocol ------------------------------------------------------
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """Actions for one observation ``(n_obs,)`` or a batch ``(N, n_obs)``.

        Returns ``(actions, state)``: float32 actions in [-1, 1] of shape ``(n_act,)``
        or ``(N, n_act)``, and ``state`` as given (the filter states live in the
        controller, one per env). ``episode_start`` (bool, or (N,) bools) marks the
        envs whose observation is the first of an episode: their filters restart
        from rest. ``deterministic`` is accepted and ignored (the controllers are).
        """
        obs, single = self._check_observation(observation)
        n = obs.shape[0]
        starts = self._check_starts(episode_start, n, single)
        if self._batch != n:
            self._allocate(n)
            self._batch = n
            starts = np.ones(n, dtype=bool)
        act = self._compute(obs, starts)
        act = np.clip(act, -1.0, 1.0).astype(np.float32)
        return (act[0] if single else act), state

    def reset(self):
        """Forget every env's filter state (the next call starts from rest)."""
        self._batch = None

    def __call__(self, observation):
        return self.predict(observation)[0]

    def discrete_realisation(self) -> DiscreteRealisation:
        """This controller as a :class:`DiscreteRealisation` (ValueError for those that have none)."""
        raise ValueError(f"{self.name}: has no discrete-time linear realisation")

    # -- helpers -----------------------------------------------------------
    def _check_observation(self, observation):
        try:
            obs = np.asarray(observation, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{self.name}: observation must be a numeric array of shape ({self.n_obs},) or "
                             f"(N, {self.n_obs}), got {type(observation).__name__}") from exc
        if obs.ndim == 1 and obs.shape[0] == self.n_obs:
            single = True
            obs = obs[None]
        elif obs.ndim == 2 and obs.shape[1] == self.n_obs and obs.shape[0] >= 1:
            single = False
        else:
            raise ValueError(f"{self.name}: observation must have shape ({self.n_obs},) or (N, {self.n_obs}) "
                             f"(observe={self.observe!r}), got {obs.shape}")
        if not np.all(np.isfinite(obs)):
            raise ValueError(f"{self.name}: observation of shape {obs.shape} (expected ({self.n_obs},) or "
                             f"(N, {self.n_obs})) contains NaN or inf")
        return obs, single

    def _check_starts(self, episode_start, n, single):
        if episode_start is None:
            return np.zeros(n, dtype=bool)
        s = np.asarray(episode_start)
        if s.ndim == 0 or (single and s.size == 1):
            return np.full(n, bool(s.reshape(-1)[0]))
        if s.shape != (n,):
            raise ValueError(f"{self.name}: episode_start must be a bool or have shape ({n},), got {s.shape}")
        return s.astype(bool)

    def _allocate(self, n: int):
        pass

    def _compute(self, obs, starts):  # pragma: no cover - abstract
        raise NotImplementedError


class PassiveController(Controller):
    """The zero action: the passive suspension of Table 2 (actuator off, damper at b_s)."""

    name = "passive"
    OPTION_NAMES = ()

    def __init__(self, spec: EnvSpec):
        super().__init__(spec)
        self.options = {}

    def _compute(self, obs, starts):
        return np.zeros((obs.shape[0], self.n_act))

    def discrete_realisation(self) -> DiscreteRealisation:
        """No state, no measurement: the zero action."""
        idx = self.spec.block_indices()
        z = np.zeros
        return DiscreteRealisation(z((0, 0)), z((0, 0)), z((2, 0)), z((2, 0)), z((0, 2)), z((0, 0)),
                                   z((0, idx.shape[1])), idx, self.control_dt_s)


class LinearController(Controller):
    """A discrete LTI filter per corner from measurements to ``[F_cmd, u_d]`` [N].

    Per corner: ``m = S · block`` (``block`` the corner's observation block, ``S``
    the measurement matrix), then ``f = C x + D m``, ``x ← A x + B m``, and the
    action ``clip(f / [F_max, F_d], −1, 1)``. The same filter runs on each corner;
    the state has shape (N, n_corners, n_x).
    """

    def __init__(self, spec: EnvSpec, measurement_matrix: np.ndarray, system: control.StateSpace,
                 measurement_names: tuple):
        super().__init__(spec)
        S = np.asarray(measurement_matrix, dtype=float)
        self.measurement_matrix = S
        self.measurement_names = tuple(measurement_names)
        sysd = system
        if not control.isdtime(sysd, strict=True) and sysd.nstates > 0:
            raise ValueError("LinearController: the filter must be discrete (use design.discretise)")
        self.system = sysd
        self._A = np.asarray(sysd.A, dtype=float).reshape(sysd.nstates, sysd.nstates)
        self._B = np.asarray(sysd.B, dtype=float).reshape(sysd.nstates, S.shape[0])
        self._C = np.asarray(sysd.C, dtype=float).reshape(2, sysd.nstates)
        self._D = np.asarray(sysd.D, dtype=float).reshape(2, S.shape[0])
        self._scale = np.array([spec.force_limit_N, spec.damper_force_range_N])
        self._idx = spec.block_indices()
        self._x = np.zeros((0, spec.n_corners, self._A.shape[0]))

    def _allocate(self, n):
        self._x = np.zeros((n, self.spec.n_corners, self._A.shape[0]))

    def _compute(self, obs, starts):
        if starts.any():
            self._x[starts] = 0.0
        m = obs[:, self._idx] @ self.measurement_matrix.T  # (N, n_c, n_m)
        x = self._x
        f = m @ self._D.T
        if x.shape[-1]:
            f += x @ self._C.T
            self._x = x @ self._A.T + m @ self._B.T
        return (f / self._scale).reshape(obs.shape[0], self.n_act)

    @property
    def filter_state(self) -> np.ndarray:
        """Copy of the per-env filter state, shape (N, n_corners, n_x)."""
        return self._x.copy()

    def discrete_realisation(self) -> DiscreteRealisation:
        """The filter in action units: ``C/[F_max, F_d]``, ``D/[F_max, F_d]``, no feedback of the action, at rest."""
        n_x, n_m = self._B.shape
        s = self._scale[:, None]
        return DiscreteRealisation(self._A.copy(), self._B.copy(), self._C / s, self._D / s, np.zeros((n_x, 2)),
                                   np.zeros((n_x, n_m)), self.measurement_matrix.copy(), self._idx.copy(),
                                   self.control_dt_s, self.measurement_names)

    def output_map(self) -> control.StateSpace:
        """The per-corner controller as a discrete system from the observation block to ``[F_cmd, u_d]`` [N]."""
        S = self.measurement_matrix
        return control.ss(self._A, self._B @ S, self._C, self._D @ S, self.control_dt_s)

    def closed_loop(self, observe: str | None = None) -> control.StateSpace:
        """Discrete closed loop of one linear corner with this controller at the env's control step.

        The plant is :func:`baselines.design.sampled_plant` (nominal parameters, the
        env's actuator lag; no saturation, no damper projection).
        """
        plant = design.sampled_plant(self.spec.corner, self.spec.actuators, self.control_dt_s,
                                     observe or self.observe)
        return design.close_loop(plant, self.output_map())

    def closed_loop_eigenvalues(self) -> np.ndarray:
        """Eigenvalues of :meth:`closed_loop` (inside the unit circle when the loop is stable)."""
        return np.linalg.eigvals(np.asarray(self.closed_loop().A))


def measurement_matrix(block, names):
    """Measurement matrix selecting/combining observation-block channels: names -> rows."""
    S = np.zeros((len(names), len(block)))
    for i, expr in enumerate(names):
        for sign, ch in expr:
            S[i, block.index(ch)] += sign
    return S


def check_method(cls, name, method):
    """Raise ValueError unless ``method`` is one of :data:`baselines.design.DISCRETISATIONS` (option ``name``)."""
    if method not in design.DISCRETISATIONS:
        raise ValueError(f"{cls}: {name} must be one of {', '.join(design.DISCRETISATIONS)}, got {method!r}")


def check_positive(cls, name, value, allow_zero=False):
    """``value`` as a float if it is a finite number > 0 (>= 0 with ``allow_zero``), else ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
            or not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        raise ValueError(f"{cls}: {name} must be a finite number {'>=' if allow_zero else '>'} 0, got {value!r}")
    return float(value)

