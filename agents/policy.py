"""A trained SB3 model as a controller on the raw env (SB3's ``predict`` protocol).

The model was trained behind ``VecNormalize`` (over ``VecFrameStack`` when a history
is used), so it expects stacked, normalised observations. :class:`TrainedPolicy`
applies the frame stack and the saved observation normalisation itself, one history per env
(reset at ``episode_start``), so the shared evaluator
(:func:`hyperloop_env.metrics.evaluation.rollout`) can call it on the env's raw
observations, single or batched, like any classical controller.
:func:`load_policy` rebuilds the whole thing from a model zip and the files saved
beside it (``vecnormalize.pkl``, the run's ``config.yml``), and attaches where the model
was trained (:mod:`agents.distribution`): its ``training_distribution`` and an
``out_of_distribution(env_id, env_kwargs)`` check, warning when it is loaded for an env
outside that distribution.
"""

from __future__ import annotations

import json
import pickle
import re
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np

import hyperloop_env  # registers the env ids

from . import distribution as dist
from .algorithms import algo_class
from .config import normalize_kwargs
from .distribution import RETIRED_IDS
from .residual import ResidualPolicy, make_base_controller

__all__ = ["ObsNormalizer", "TrainedPolicy", "load_policy", "load_model", "detect_algo", "companion_files",
           "run_dir_of", "run_config", "training_distribution_of", "RETIRED_IDS"]

_CHECKPOINT = re.compile(r"^(?P<prefix>.+)_(?P<steps>\d+)_steps\.zip$")


class ObsNormalizer:
    """VecNormalize's observation transform, ``clip((obs - mean) / sqrt(var + eps), -clip, clip)``, frozen."""

    def __init__(self, mean, var, clip_obs: float = 10.0, epsilon: float = 1e-8):
        self.mean = np.array(mean, dtype=np.float64)
        self.var = np.array(var, dtype=np.float64)
        self.clip_obs = float(clip_obs)
        self.epsilon = float(epsilon)

    @classmethod
    def from_vecnormalize(cls, vn) -> "ObsNormalizer | None":
        """A snapshot of a ``VecNormalize``'s statistics; None if it does not normalise observations."""
        if vn is None or not getattr(vn, "norm_obs", False):
            return None
        return cls(vn.obs_rms.mean, vn.obs_rms.var, vn.clip_obs, vn.epsilon)

    @classmethod
    def load(cls, path: str | Path) -> "ObsNormalizer | None":
        """From a ``VecNormalize.save`` pickle (ValueError if it is not one)."""
        try:
            with open(path, "rb") as f:
                vn = pickle.load(f)
            return cls.from_vecnormalize(vn)
        except (pickle.UnpicklingError, EOFError, AttributeError, ImportError, TypeError) as e:
            raise ValueError(f"{path}: not a VecNormalize pickle ({type(e).__name__}: {e})") from None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        z = (np.asarray(obs, dtype=np.float64) - self.mean) / np.sqrt(self.var + self.epsilon)
        return np.clip(z, -self.clip_obs, self.clip_obs).astype(np.float32)


class TrainedPolicy:
    """An SB3 model behind its observation normalisation and frame stack.

    Parameters
    ----------
    model
        An SB3 model (``BaseAlgorithm``) or anything with its ``predict``.
    normalizer : ObsNormalizer or None
        Applied to the (stacked) observation, as ``VecNormalize`` did in training.
    frame_stack : int
        History length (as ``VecFrameStack(n_stack=frame_stack)`` on the raw
        observations: the newest last, zeros before the first one of an episode).
    observe : str or None
        The observation mode the model was trained on ("sensors"/"state"); the
        evaluator builds its env accordingly.
    torch_threads : int or None
        torch CPU threads for ``predict`` (None: leave torch alone). The evaluator's
        vector env runs numba kernels on the OpenMP runtime torch shares; an earlier
        numba/torch pair reset torch's thread count through it, and more than one thread
        for these small batches only costs (OpenMP spinning), so the count is checked
        and restored before each call.
    training_distribution : dict or None
        Where the model was trained (an :mod:`agents.distribution` record; :func:`load_policy`
        reads it from the run). None: not told, and :meth:`out_of_distribution` claims nothing.
    model_path : str or None
        The model file, to name the model in warnings and reports.
    """

    def __init__(self, model, normalizer: ObsNormalizer | None = None, frame_stack: int = 1,
                 observe: str | None = None, torch_threads: int | None = 1, env_overrides: dict | None = None,
                 training_distribution: dict | None = None, model_path: str | None = None):
        if int(frame_stack) < 1:
            raise ValueError(f"frame_stack must be >= 1, got {frame_stack!r}")
        self.torch_threads = None if torch_threads is None else int(torch_threads)
        self.model = model
        self.normalizer = normalizer
        self.frame_stack = int(frame_stack)
        if observe is not None:
            self.observe = observe
        # what else the model needs of the env it runs in (guideway preview: the evaluator applies these, as it does
        # for the preview baselines; the tracks do not depend on them)
        self.env_overrides = dict(env_overrides or {})
        self.training_distribution = training_distribution
        self.model_path = model_path
        self._stack: np.ndarray | None = None

    def out_of_distribution(self, env_id: str, env_kwargs: dict | None = None) -> list[str]:
        """Why evaluating on ``env_id`` with ``env_kwargs`` (over the env's defaults) is outside the
        training distribution ([]: inside, or no distribution was given).

        The evaluator builds its env in this policy's ``observe`` mode, so that replaces any
        ``observe`` in ``env_kwargs`` here too.
        """
        if self.training_distribution is None:
            return []
        kw = dict(env_kwargs or {})
        if getattr(self, "observe", None) is not None:
            kw["observe"] = self.observe
        kw.update(self.env_overrides)
        return dist.out_of_distribution(self.training_distribution, env_id, kw)

    def reset(self):
        """Forget every env's history (the next call starts new episodes)."""
        self._stack = None

    def _stacked(self, obs: np.ndarray, starts: np.ndarray) -> np.ndarray:
        n, d = obs.shape
        if self._stack is None or self._stack.shape != (n, d * self.frame_stack):
            self._stack = np.zeros((n, d * self.frame_stack), dtype=np.float32)
            starts = np.ones(n, dtype=bool)
        self._stack = np.roll(self._stack, -d, axis=1)
        self._stack[starts] = 0.0
        self._stack[:, -d:] = obs
        return self._stack.copy()

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        if single:
            obs = obs[None]
        if self.frame_stack > 1:
            if episode_start is None:
                starts = np.zeros(obs.shape[0], dtype=bool)
            else:
                starts = np.broadcast_to(np.asarray(episode_start, dtype=bool).reshape(-1), (obs.shape[0],))
            obs = self._stacked(obs, starts)
        if self.normalizer is not None:
            obs = self.normalizer(obs)
        if self.torch_threads is not None:
            import torch

            if torch.get_num_threads() != self.torch_threads:
                torch.set_num_threads(self.torch_threads)
        action, state = self.model.predict(obs, state=state, episode_start=episode_start,
                                           deterministic=deterministic)
        action = np.asarray(action, dtype=np.float32)
        return (action[0] if single else action), state

    def __repr__(self) -> str:
        return (f"TrainedPolicy({type(self.model).__name__}, normalized={self.normalizer is not None}, "
                f"frame_stack={self.frame_stack})")


# --------------------------------------------------------------------------- loading


def run_dir_of(model_path: str | Path) -> Path:
    """The run directory of a model: its folder, or the folder above ``checkpoints/``."""
    p = Path(model_path).resolve()
    return p.parent.parent if p.parent.name == "checkpoints" else p.parent


def companion_files(model_path: str | Path) -> dict:
    """Paths saved beside a model (they may not exist).

    ``runs/x/model.zip`` has ``runs/x/vecnormalize.pkl``; a checkpoint
    ``<prefix>_<N>_steps.zip`` has ``<prefix>_vecnormalize_<N>_steps.pkl`` and
    ``<prefix>_replay_buffer_<N>_steps.pkl``.
    """
    p = Path(model_path)
    m = _CHECKPOINT.match(p.name)
    if m:
        pre, n = m["prefix"], m["steps"]
        vecnorm = p.with_name(f"{pre}_vecnormalize_{n}_steps.pkl")
        buffer = p.with_name(f"{pre}_replay_buffer_{n}_steps.pkl")
        steps = int(n)
    else:
        vecnorm = p.with_name("vecnormalize.pkl")
        buffer = p.with_name("replay_buffer.pkl")
        steps = None
    run = run_dir_of(p)
    return {"vecnormalize": vecnorm, "replay_buffer": buffer, "run_dir": run, "config": run / "config.yml",
            "run_json": run / "run.json", "steps": steps}


def detect_algo(model_path: str | Path) -> str:
    """"sac", "ppo" or "td3", read from the zip's policy class (ValueError if the file is not an SB3 zip)."""
    try:
        with zipfile.ZipFile(model_path) as z:
            data = json.loads(z.read("data"))
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{model_path}: not a Stable-Baselines3 model zip ({type(e).__name__}: {e})") from None
    module = str((data.get("policy_class") or {}).get("__module__", ""))
    for algo in ("sac", "ppo", "td3"):
        if f".{algo}." in module or module.endswith(f".{algo}"):
            return algo
    if "common.policies" in module:  # PPO's ActorCriticPolicy lives in common.policies
        return "ppo"
    raise ValueError(f"{model_path}: cannot tell the algorithm from its policy class module {module!r}")


def load_model(model_path: str | Path, algo: str | None = None, env=None, device: str = "cpu", for_training=False):
    """Load an SB3 model zip; ``FileNotFoundError`` / ``ValueError`` with the path on failure."""
    p = Path(model_path)
    if not p.is_file():
        raise FileNotFoundError(f"model file not found: {p}")
    algo = algo or detect_algo(p)
    custom = None
    if not for_training:
        # predict needs no schedules; this also loads models whose schedules cannot be unpickled here
        custom = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
    try:
        return algo_class(algo).load(p, env=env, device=device, custom_objects=custom)
    except Exception as e:  # noqa: BLE001 - zipfile, pickle, torch and KeyErrors all mean "corrupt"
        raise ValueError(f"cannot load {algo} model {p}: {type(e).__name__}: {e}") from None


def _read_run_config(model_path):
    """(algo, env_id, hyperparameters) from the run's run.json / config.yml, or Nones."""
    import yaml

    files = companion_files(model_path)
    algo = env_id = hp = None
    if files["run_json"].is_file():
        try:
            meta = json.loads(files["run_json"].read_text())
            algo, env_id = meta.get("algo"), meta.get("env_id")
        except (json.JSONDecodeError, AttributeError):
            pass
    if files["config"].is_file():
        try:
            data = yaml.safe_load(files["config"].read_text()) or {}
        except yaml.YAMLError:
            data = {}
        if isinstance(data, dict) and data:
            if env_id in data:
                hp = data[env_id]
            elif len(data) == 1 and isinstance(next(iter(data.values())), dict):
                env_id, hp = next(iter(data.items()))
    return algo, env_id, hp


def run_config(model_path: str | Path) -> tuple:
    """``(algo, env_id, hyperparameters)`` of the run that saved ``model_path``, from its ``run.json`` /
    ``config.yml`` (Nones where they are missing or unreadable), as :func:`load_policy` reads them."""
    return _read_run_config(model_path)


def training_distribution_of(model_path: str | Path) -> dict:
    """Where the model at ``model_path`` was trained: an :mod:`agents.distribution` record.

    The run's ``run.json`` ``"training_distribution"``; for a run that predates it, rebuilt
    from ``config.yml`` (the env id and its ``env_kwargs`` / ``conditions``) and marked
    ``"reconstructed": true``; a retired env id is recorded as ``"retired_env_id"``. Without
    readable run files: a record saying the training configuration is unknown.
    """
    files = companion_files(model_path)
    if files["run_json"].is_file():
        try:
            recorded = json.loads(files["run_json"].read_text()).get("training_distribution")
            if recorded is not None:
                return dist.check_distribution(recorded)
        except (json.JSONDecodeError, AttributeError, UnicodeDecodeError, ValueError):
            pass  # rebuilt from config.yml below
    _, env_id, hp = _read_run_config(model_path)
    if env_id is None or not isinstance(hp, dict):
        return dist.unknown_distribution(f"no readable run.json / config.yml in {files['run_dir']}")
    try:
        record = dist.training_distribution(env_id, hp)
    except ValueError as e:
        return dist.unknown_distribution(f"{files['config']}: {e}")
    record["reconstructed"] = True
    return record


#: env arguments a model takes from its training configuration wherever it is evaluated (what it observes)
PREVIEW_FIELDS = ("preview_s", "preview_noise_m")


def load_policy(model_path: str | Path, env_id: str | None = None, env_kwargs: dict | None = None,
                device: str = "cpu", algo: str | None = None, hyperparams: dict | None = None,
                torch_threads: int | None = 1, without_normalization: bool = False):
    """A model zip as a controller on the raw env: :class:`TrainedPolicy` (plus
    :class:`~agents.residual.ResidualPolicy` for a residual agent).

    Reads ``vecnormalize.pkl`` beside the model (or the checkpoint's own), and the
    run's ``config.yml`` for the frame stack, the residual setting and the
    observation mode (else ``hyperparams``, else it infers the frame stack from the
    model's observation size and assumes no residual).

    The policy carries ``training_distribution`` (:func:`training_distribution_of`: from the
    run's files, never from ``hyperparams``, which may hold the evaluation's overrides) and
    ``out_of_distribution(env_id, env_kwargs)``. Loading it for an evaluation outside that
    distribution warns once (a ``UserWarning`` naming every reason): ``env_id`` / ``env_kwargs``
    as given (``env_kwargs`` over the env's defaults; None: the training env's arguments).
    A model trained on a retired id (``RETIRED_IDS``) is evaluated on the id that replaced it
    and is always outside (the dynamics differ).

    ``torch_threads``: see :class:`TrainedPolicy`.

    A model whose run config says it was trained with ``normalize`` (or whose config is
    missing, so nobody can tell) needs its VecNormalize statistics: without them it would
    act on unnormalised observations and score wrongly (SAC 1.53 instead of 0.99 on the
    same seed), so that is refused unless ``without_normalization=True`` states that the
    model was trained without them.

    Raises ``FileNotFoundError`` for a missing file and ``ValueError`` for one that
    cannot be loaded or does not fit the env.
    """
    p = Path(model_path)
    if not p.is_file():
        raise FileNotFoundError(f"model file not found: {p}")
    run_algo, run_env, run_hp = _read_run_config(p)
    run_env = RETIRED_IDS.get(run_env, run_env)  # warned below, with any other reason
    training = training_distribution_of(p)
    hp = dict(hyperparams if hyperparams is not None else (run_hp or {}))
    algo = algo or run_algo
    env_id = env_id or run_env or hyperloop_env.POD_ID
    model = load_model(p, algo, device=device)
    files = companion_files(p)
    normalizer = ObsNormalizer.load(files["vecnormalize"]) if files["vecnormalize"].is_file() else None
    if normalizer is None and not without_normalization:
        config_says_none = run_hp is not None and hyperparams is None and normalize_kwargs(hp) is None
        if hyperparams is not None:
            config_says_none = normalize_kwargs(hp) is None
        if not config_says_none:
            why = ("its run config asks for VecNormalize" if run_hp is not None or hyperparams is not None
                   else f"there is no run config ({files['config']}) saying it was trained without them")
            raise ValueError(f"{p}: the normalisation statistics {files['vecnormalize']} are missing and {why}; "
                             "evaluating without them gives wrong numbers. Restore the file, or state that the "
                             "model was trained without normalisation (without_normalization=True; on the command "
                             "line --without-normalization)")
    train_kwargs = dict(hp.get("env_kwargs") or {})
    kw = {**train_kwargs, **(env_kwargs or {})}
    kw.update({k: train_kwargs[k] for k in PREVIEW_FIELDS if k in train_kwargs})  # the model's own preview
    observe = train_kwargs.get("observe", kw.get("observe", "sensors"))
    kw["observe"] = observe
    probe = gym.make(env_id, **kw)
    try:
        n_obs = int(probe.observation_space.shape[0])
        # a residual with residual_observe_base also sees the base's action after the env's observation
        observe_base = bool(hp.get("residual") and hp.get("residual_observe_base"))
        n_base = int(np.prod(probe.action_space.shape)) if observe_base else 0
        model_obs = int(model.observation_space.shape[0])
        frame_stack = int(hp.get("frame_stack") or 0) or max(model_obs // (n_obs + n_base), 1)
        if model_obs != (n_obs + n_base) * frame_stack:
            seen = f"{n_obs} + the base's {n_base} actions" if n_base else f"{n_obs}"
            raise ValueError(f"{p}: the model takes observations of size {model_obs}, but {env_id} "
                             f"(observe={observe!r}) gives {seen} (x frame_stack {frame_stack})")
        if normalizer is not None and normalizer.mean.shape != (model_obs,):
            raise ValueError(f"{files['vecnormalize']}: statistics of size {normalizer.mean.shape}, the model "
                             f"takes {model_obs}")
        overrides = {k: train_kwargs[k] for k in PREVIEW_FIELDS if k in train_kwargs}
        policy = TrainedPolicy(model, normalizer, frame_stack, observe=observe, torch_threads=torch_threads,
                               training_distribution=training, model_path=str(p), env_overrides=overrides)
        if hp.get("residual"):
            base = make_base_controller(hp.get("residual_base", "lead_pd"), probe)
            policy = ResidualPolicy(policy, base, hp.get("residual_scale", 0.5), observe_base=observe_base)
    finally:
        probe.close()
    dist.warn_if_out_of_distribution(policy, env_id, train_kwargs if env_kwargs is None else env_kwargs,
                                     stacklevel=3)  # the warning points at load_policy's caller
    return policy
