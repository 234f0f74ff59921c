"""Training on a mixture of conditions: a VecEnv whose groups of pods change condition every episode.

The hyperparameter ``conditions`` names the training distribution: ``"suite:standard"``
(the env arguments of every condition of that suite, :mod:`hyperloop_env.benchmark.suite`: the
suite's seeds are never used, training draws its own below 1,000,000) or a list of
env-argument dicts, each applied over ``env_kwargs``. :func:`resolve_conditions` turns the
former into the latter (what ``config.yml`` then records).

:class:`ConditionMixVecEnv` holds ``n_envs / group_size`` groups of ``group_size`` pods.
Each group is a native batched vector env (:func:`hyperloop_env.envs.sb3.make_sb3_vec_env`)
of one condition, optionally under a residual base controller built for that condition
(:class:`agents.residual.VecResidualWrapper`: e.g. LQG, whose filter and gain depend on
the speed, the noise and the delay; with ``paired`` its reward is the improvement over that
base alone on the same track). When a group's episode ends (the time limit, the
same step for all its pods) the group draws a new condition and new seeds; a pod that
had ended early and restarted mid-group is cut there as truncated (SB3's
``TimeLimit.truncated`` with its ``terminal_observation``, so PPO bootstraps it).
Built envs are kept in a pool per condition and reused, so a condition's LQG design and
track buffers are built once per concurrent use, not per episode.

Written here because neither SB3 nor Gymnasium has a vector env whose sub-batches
change their construction arguments between episodes.
"""

from __future__ import annotations

import copy

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from .residual import VecResidualWrapper, make_base_controller, reset_controller

__all__ = ["ConditionMixVecEnv", "resolve_conditions", "TRAINING_SEED_LIMIT"]

#: training episodes are seeded below this (evaluation seeds start at 1,000,000; suites use their own above)
TRAINING_SEED_LIMIT = 1_000_000
#: the training seed of paired_scale's calibration episode (one per condition, passive)
CALIBRATION_SEED = 999_000
#: paired_scale's floor on a condition's cost, as a fraction of the median over the conditions
CALIBRATION_FLOOR = 1e-3


def resolve_conditions(spec, where: str = "conditions") -> list[dict] | None:
    """``None``, ``"suite:NAME_OR_FILE"`` or a list of env-argument dicts -> a list of dicts (or None)."""
    if spec is None:
        return None
    if isinstance(spec, str):
        if not spec.startswith("suite:"):
            raise ValueError(f"{where}: expected 'suite:NAME' (e.g. 'suite:standard') or a list of env-argument "
                             f"mappings, got {spec!r}")
        from hyperloop_env.benchmark.suite import load_suite

        s = load_suite(spec[len("suite:"):])
        return [copy.deepcopy(c.env_kwargs) for c in s.conditions]
    if not isinstance(spec, (list, tuple)) or not spec or not all(isinstance(c, dict) for c in spec):
        raise ValueError(f"{where}: expected a non-empty list of env-argument mappings, got {spec!r}")
    return [copy.deepcopy(dict(c)) for c in spec]


class _Group:
    """One built condition: the (residual-wrapped) native vector env of ``group_size`` pods.

    With ``paired`` (a residual only) a twin of the pods runs the residual's base alone on the same seeds, and
    :meth:`step` returns the pods' rewards minus their twins' (see :class:`ConditionMixVecEnv`).
    """

    # defaults of the attributes added with the pairing: a training env pickled before it (a checkpoint's) resumes
    twin = twin_base = _twin_obs = _twin_start = _twin_rew = None
    _steps = 0
    scale = None  # paired_scale: "condition" divides the paired comfort by the condition's passive cost
    cost = None  # that cost per pod-step (ConditionMixVecEnv.condition_cost: one calibration episode)

    def __init__(self, env_id, kwargs, group_size, residual, paired=False, twin=None, scale=None):
        from hyperloop_env.envs.sb3 import make_sb3_vec_env

        self.scale = scale

        self.venv = make_sb3_vec_env(env_id, n_envs=group_size, seed=0, **kwargs)
        self.inner = self.venv
        if residual is not None:
            base, scale, *rest = residual
            self.venv = VecResidualWrapper(self.venv, base=base, scale=scale, penalty=rest[0] if rest else 0.0,
                                           observe_base=bool(rest[1]) if len(rest) > 1 else False)
            if paired:
                twin = base
        if twin is not None:
            self.twin = make_sb3_vec_env(env_id, n_envs=group_size, seed=0, **kwargs)
            # passive is the zero action (of any observation, preview included): no controller to run
            self.twin_base = None if twin == "passive" else make_base_controller(twin, self.twin)
        self.max_steps = int(self.inner.venv.unwrapped.max_episode_steps)  # the time limit: all pods at once

    def start(self, seed: int) -> np.ndarray:
        """New episodes for the pods (and their twins) from ``seed``; the pods' first observations."""
        self.venv.seed(seed)
        obs = self.venv.reset()
        if self.twin is not None:
            self.twin.seed(seed)
            self._twin_obs = self.twin.reset()
            self._twin_start = np.ones(self.twin.num_envs, dtype=bool)
            self._twin_rew = np.zeros(self.twin.num_envs, dtype=np.float32)
            self._steps = 0
            if self.twin_base is not None:
                reset_controller(self.twin_base)
        return obs

    def step(self, actions):
        if self.twin is None:
            return self.venv.step(actions)
        if self.twin_base is None:
            base_actions = np.zeros((self.twin.num_envs,) + self.twin.action_space.shape, dtype=np.float32)
        else:
            base_actions, _ = self.twin_base.predict(self._twin_obs, episode_start=self._twin_start,
                                                     deterministic=True)
        self.twin.step_async(np.clip(np.asarray(base_actions, dtype=np.float32), -1.0, 1.0))
        obs, rew, done, infos = self.venv.step(actions)
        self._twin_obs, twin_rew, twin_done, twin_infos = self.twin.step_wait()
        self._steps += 1
        twin_done = np.asarray(twin_done, dtype=bool)
        twin_rew = np.asarray(twin_rew, dtype=np.float32)
        # a twin that ends early alone carries its termination penalty (50 per step left) in this step's reward:
        # subtract its reward of the step before instead (ended together, the two penalties cancel)
        alone = twin_done & ~np.asarray(done, dtype=bool) & (self._steps < self.max_steps)
        subtract = np.where(alone, self._twin_rew, twin_rew)
        self._twin_start = twin_done.copy()
        self._twin_rew = twin_rew
        paired = np.asarray(rew, dtype=np.float32) - subtract
        if self.scale == "condition":
            paired = self._scaled(paired, done, twin_done, alone, twin_rew, infos, twin_infos)
        return obs, paired, done, infos

    def passive_cost(self, seed: int) -> float:
        """The mean cost per pod-step (minus the reward, termination penalties aside) of the twins running passive
        for one whole episode from ``seed``: the condition's scale for ``paired_scale``."""
        n = self.twin.num_envs
        self.twin.seed(seed)
        self.twin.reset()
        zeros = np.zeros((n,) + self.twin.action_space.shape, dtype=np.float32)
        total, count = 0.0, 0
        for _ in range(self.max_steps):
            self.twin.step_async(zeros)
            _, rew, done, infos = self.twin.step_wait()
            rew = np.asarray(rew, dtype=np.float64)
            for j in np.flatnonzero(done):
                rew[j] -= float(infos[j].get("reward_terms", {}).get("termination", 0.0)) if infos[j] else 0.0
            total += float(-rew.sum())
            count += n
        return total / count

    def _scaled(self, paired, done, twin_done, alone, twin_rew, infos, twin_infos):
        """``paired_scale: condition``: the paired reward's non-termination part divided by the condition's passive
        cost per pod-step (:attr:`cost`, measured once per condition on a calibration episode), the termination
        penalties left as they are.

        On the mixture the conditions' costs differ by three orders of magnitude (a 1 mm step against 4x the
        roughness), so an unscaled return is the rough conditions' alone and a policy may add noise or oscillate
        where the track is smooth; scaled, an episode's mean reward per step is the share of passive's cost the
        pod saved (1: none left, 0: passive's, as the suite's score per condition; single steps of a transient,
        such as the 1 mm step, reach more). The penalties stay unscaled so that an early end still costs 50 per
        step left against at most about 1 per step of comfort gained on average."""
        done = np.asarray(done, dtype=bool)

        def penalty(ended, inf):
            out = np.zeros(len(ended), dtype=np.float64)
            for j in np.flatnonzero(ended):
                out[j] = float(inf[j].get("reward_terms", {}).get("termination", 0.0)) if inf[j] else 0.0
            return out

        pen = penalty(done, infos) - np.where(alone, 0.0, penalty(twin_done, twin_infos))
        return ((paired - pen) / self.cost + pen).astype(np.float32)

    def close(self):
        self.venv.close()
        if self.twin is not None:
            self.twin.close()


class ConditionMixVecEnv(VecEnv):
    """``n_envs`` pods in groups of ``group_size``, each group a condition drawn per episode.

    Parameters
    ----------
    env_id, env_kwargs
        The env and the arguments common to every condition.
    conditions
        Env-argument dicts applied over ``env_kwargs``, one per condition.
    n_envs, group_size
        Pods in all and per group (``n_envs`` a multiple of ``group_size``).
    seed
        Seeds the condition draws and the episodes' seeds (all below :data:`TRAINING_SEED_LIMIT`).
    residual
        ``(base controller name, scale[, penalty[, observe_base]])`` to train a residual on that base, or None.
    weights
        Probabilities of the conditions (default: uniform).
    twin
        Without a residual: the name of a controller (e.g. ``"passive"``) whose twin pods give the control
        variate ``paired`` gives a residual: each pod's reward is its own minus its twin's on the same
        condition and seed (the twin does not depend on the agent, so the best policy is unchanged).
    paired
        With a residual: each pod's reward is its own minus that of a twin pod running the base controller
        alone on the same condition and seed (the same track, sensor noise and parameter draws). The twin does
        not depend on the agent, so the expected return of every policy moves by the same constant and the
        best policy is unchanged; what the difference removes is the roughness's share of the return's
        variance, which otherwise buries a residual's small gain over a strong base (a control variate, as
        common random numbers in simulation). Early ends: a pod's own carries its termination penalty (50 per
        step left) into its paired reward; at a twin's that the pod does not share, the twin's reward of the
        step before is subtracted instead of the penalty-laden one; after either, the two run different
        episodes until their group's ends (the difference is then noise, not a pairing). Exact up to a pod's
        early end; after it, the twin rewards its finished episode no longer subtracts (about 1 per step on
        nominal roughness) are small beside its penalty. Costs a second env and base per group.
    scale
        With ``paired`` or ``twin``: ``"condition"`` divides each pod's paired reward (its termination penalties
        aside) by that condition's passive cost per pod-step, measured once on a calibration episode
        (:data:`CALIBRATION_SEED`, passive, ``condition_cost``; :meth:`_Group._scaled`), so every condition
        weighs the same in the return; None (default) leaves it as it is.
    """

    paired = False  # (a mixture pickled before the pairing existed resumes unpaired)
    twin = None
    scale = None

    def __init__(self, env_id: str, env_kwargs: dict, conditions: list[dict], n_envs: int, group_size: int = 8,
                 seed: int = 0, residual: tuple | None = None, weights=None, paired: bool = False,
                 twin: str | None = None, scale: str | None = None):
        if group_size < 1 or n_envs % group_size:
            raise ValueError(f"n_envs ({n_envs}) must be a positive multiple of the group size ({group_size})")
        if not conditions:
            raise ValueError("conditions: at least one is needed")
        self.env_id = env_id
        self.kwargs = [{**dict(env_kwargs), **dict(c)} for c in conditions]
        self.group_size = int(group_size)
        self.n_groups = n_envs // group_size
        self.residual = residual
        if paired and residual is None:
            raise ValueError("paired: needs a residual (the twin pods run its base controller alone)")
        if twin is not None and residual is not None:
            raise ValueError("twin: for an agent without a residual (a residual's twin is its base: paired)")
        self.paired = bool(paired)
        self.twin = twin
        if scale not in (None, "condition"):
            raise ValueError(f"scale: None or 'condition', got {scale!r}")
        if scale is not None and not (paired or twin is not None):
            raise ValueError("scale: scales a paired reward (paired or twin)")
        self.scale = scale
        w = np.ones(len(conditions)) if weights is None else np.asarray(weights, dtype=float)
        if w.shape != (len(conditions),) or not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
            raise ValueError(f"weights must be {len(conditions)} non-negative numbers, not all 0; got {weights!r}")
        self.weights = w / w.sum()
        self.rng = np.random.default_rng(seed)
        self._pool: dict[int, list[_Group]] = {}
        # one group of every condition now (into the pool, so nothing is wasted): a condition that does not
        # build, or builds with other spaces, fails here and not in the middle of training
        for k in range(len(self.kwargs)):
            try:
                g = self._take(k)
            except (TypeError, ValueError) as e:
                raise ValueError(f"condition {k} {conditions[k]!r}: {e}") from None
            if k == 0:
                obs_space, act_space = g.venv.observation_space, g.venv.action_space
            elif g.venv.observation_space != obs_space or g.venv.action_space != act_space:
                raise ValueError(f"condition {k} {conditions[k]!r} has the spaces {g.venv.observation_space}, "
                                 f"{g.venv.action_space}; condition 0 {obs_space}, {act_space}: a mixture needs "
                                 "the same observation and action in every condition")
            self._give(k, g)
        # paired_scale: each condition's passive cost per pod-step on one calibration episode (a training seed)
        self.condition_cost = None
        if scale is not None:
            costs = []
            for k in range(len(self.kwargs)):
                g = self._take(k)
                c = g.passive_cost(CALIBRATION_SEED)
                if not np.isfinite(c):
                    raise ValueError(f"condition {k} {conditions[k]!r}: paired_scale: passive's cost per step on the "
                                     f"calibration episode is {c!r}")
                costs.append(c)
                self._give(k, g)
            # a floor: on a flat track passive costs ~1e-32 and there is nothing to gain; it weighs like the least
            # of the others (1e-3 x their median: the standard suite's 1 mm step costs 4.6e-4 x its median)
            floor = CALIBRATION_FLOOR * float(np.median(costs))
            if not floor > 0.0:
                raise ValueError("paired_scale: passive costs nothing on the calibration episodes of most conditions: "
                                 "nothing to scale by")
            self.condition_cost = [max(c, floor) for c in costs]
            for k, lst in self._pool.items():
                for g in lst:
                    g.cost = self.condition_cost[k]
        self.render_mode = None  # the pods are not rendered (SB3's VecEnv asks before it starts)
        super().__init__(n_envs, obs_space, act_space)
        self.groups: list[tuple[int, _Group] | None] = [None] * self.n_groups
        self.steps = np.zeros(self.n_groups, dtype=np.int64)
        self.limits = np.zeros(self.n_groups, dtype=np.int64)
        self._actions = None
        self.condition_counts = np.zeros(len(conditions), dtype=np.int64)

    # ------------------------------------------------------------------ pool
    def _take(self, k: int) -> _Group:
        free = self._pool.setdefault(k, [])
        g = free.pop() if free else _Group(self.env_id, self.kwargs[k], self.group_size, self.residual, self.paired,
                                               getattr(self, "twin", None), getattr(self, "scale", None))
        costs = getattr(self, "condition_cost", None)
        if costs is not None:
            g.cost = costs[k]
        return g

    def _give(self, k: int, g: _Group) -> None:
        self._pool.setdefault(k, []).append(g)

    def _start_group(self, i: int) -> np.ndarray:
        if self.groups[i] is not None:
            self._give(*self.groups[i])
        k = int(self.rng.choice(len(self.kwargs), p=self.weights))
        g = self._take(k)
        self.groups[i] = (k, g)
        self.condition_counts[k] += 1
        obs = g.start(int(self.rng.integers(0, TRAINING_SEED_LIMIT - self.group_size)))
        self.steps[i] = 0
        self.limits[i] = g.max_steps
        return obs

    def _slice(self, i: int) -> slice:
        return slice(i * self.group_size, (i + 1) * self.group_size)

    # ------------------------------------------------------------------ VecEnv
    def reset(self):
        obs = [self._start_group(i) for i in range(self.n_groups)]
        return np.concatenate(obs, axis=0)

    def step_async(self, actions):
        self._actions = np.asarray(actions)

    def step_wait(self):
        obs_all, rew_all, done_all, infos_all = [], [], [], []
        for i in range(self.n_groups):
            _, g = self.groups[i]
            obs, rew, done, infos = g.step(self._actions[self._slice(i)])
            self.steps[i] += 1
            infos = [dict(x) for x in infos]
            if self.steps[i] >= self.limits[i]:
                # the group's episode is over: pods still running (restarted after an early end) are cut here
                for j in range(self.group_size):
                    if not done[j]:
                        infos[j]["terminal_observation"] = obs[j].copy()
                        infos[j]["TimeLimit.truncated"] = True
                done = np.ones(self.group_size, dtype=bool)
                obs = self._start_group(i)
            obs_all.append(obs)
            rew_all.append(rew)
            done_all.append(done)
            infos_all.extend(infos)
        return (np.concatenate(obs_all, axis=0), np.concatenate(rew_all).astype(np.float32),
                np.concatenate(done_all), infos_all)

    def close(self):
        for lst in self._pool.values():
            for g in lst:
                g.close()
        for entry in self.groups:
            if entry is not None:
                entry[1].close()

    def seed(self, seed=None):
        self.rng = np.random.default_rng(seed)
        return [seed] * self.num_envs

    def get_attr(self, attr_name, indices=None):
        value = getattr(self, attr_name)  # AttributeError for an unknown name, as SB3's VecEnvs
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name, value, indices=None):
        if indices is not None and list(self._indices(indices)) != list(range(self.num_envs)):
            raise NotImplementedError("ConditionMixVecEnv: attributes are shared by all pods (indices=None)")
        setattr(self, attr_name, value)

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        raise NotImplementedError("ConditionMixVecEnv: env_method is not supported (the groups change)")

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._indices(indices)]

    def _indices(self, indices):
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices

