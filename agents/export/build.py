"""One ONNX graph of a whole controller: a trained model (its normalisation, history, network, residual
base) or a classical one, with its filter state as an explicit input and output.

Signature of every exported graph::

    inputs   obs    float32 [batch, n_obs]     the env's raw observation
             state  float32 [batch, n_state]   zeros at an episode's start
    outputs  action      float32 [batch, n_act]
             next_state  float32 [batch, n_state]   feed back as ``state`` at the next step

State layout (``metadata_props["state_layout"]``, JSON): column 0 is the "started" flag (0 at an
episode's start, 1 after the first step), so a row of zeros is the start of an episode for every
part, also those whose initial state is not zero (the LQR's ``ż_s,prev`` starts at the first
``ż_s``): the graph puts the initial state in itself where the flag is 0. Then the frame history
(float32, the newest observation last), then the classical controller's float64 state, stored as
two float32 per value by default (``precision="split"``: ``hi = float32(x)``, ``lo = float32(x − hi)``,
``x = hi + lo``, about 48 significant bits), so the filter's recursion keeps the float64 of the
Python controller while the interface stays float32; ``precision="float32"`` rounds it each step
(docs/export.md measures both).

MPC cannot be exported: each of its actions is the solution of a constrained QP (OSQP), which
no fixed graph of arithmetic computes (ONNX has no QP solver operator); :class:`NotExportable`
says so.
"""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np

import hyperloop_env
from hyperloop_env import plugins
from hyperloop_env.envs import tasks

from ..distribution import resolved_env_config
from ..policy import PREVIEW_FIELDS, TrainedPolicy, load_policy, run_config
from ..residual import ResidualPolicy
from . import graph as gr

__all__ = ["NotExportable", "NOT_EXPORTABLE", "FORMAT_VERSION", "export_policy", "export_model", "export_controller",
           "action_labels", "design_config", "IGNORED_FOR_DESIGN"]

#: ``metadata_props["format"]`` of the graphs this module writes
FORMAT_VERSION = "1"
#: env arguments that do not change an exported controller (the track is not its input's layout or design)
IGNORED_FOR_DESIGN = ("scenario", "episode_s")


class NotExportable(ValueError):
    """The controller cannot be one static ONNX graph (the message says why)."""


#: registered controllers that cannot be exported, and why
NOT_EXPORTABLE = {
    "mpc": "mpc cannot be exported to ONNX: each of its actions is the solution of a constrained quadratic program "
           "(OSQP, iterated to a tolerance, with active-set changes and an LQR fallback), not a fixed sequence of "
           "arithmetic; ONNX has no QP-solver operator, so no static graph computes it. Export preview_lqr (the same "
           "model and cost without the travel constraint) or run the MPC in Python",
}


def action_labels(n_corners: int) -> list[str]:
    """What each action entry commands: ``F_cmd/F_max`` and ``u_d/F_d`` of each corner, in [-1, 1]."""
    corners = ["front", "rear"] if n_corners == 2 else [""]
    out = []
    for c in corners:
        sfx = f"_{c}" if c else ""
        out += [f"actuator_force_command{sfx} [F_cmd/F_max]", f"damper_force_command{sfx} [u_d/F_d]"]
    return out


def design_config(env_id: str, env_kwargs: dict) -> dict:
    """The resolved env configuration that a controller's design reads (:data:`IGNORED_FOR_DESIGN` left out)."""
    cfg = resolved_env_config(env_id, env_kwargs)
    return {k: v for k, v in cfg.items() if k not in IGNORED_FOR_DESIGN}


# --------------------------------------------------------------------------- the classical part


def _classical_part(ctrl):
    """``(kind, n_values, emit)`` for a baselines controller; NotExportable for those that cannot be a graph."""
    from baselines.base import Controller
    from baselines.lqg import LQGController
    from baselines.mpc import MPC
    from baselines.preview_control import PreviewLQR

    name = getattr(ctrl, "name", type(ctrl).__name__)
    if isinstance(ctrl, MPC):
        raise NotExportable(NOT_EXPORTABLE["mpc"])
    if isinstance(ctrl, LQGController):
        n_c = ctrl.spec.n_corners
        n = ctrl.kalman.A.shape[0] + 2
        return "lqg", n_c * n, lambda g, obs64, first, n_obs, x: gr.emit_lqg(g, ctrl, obs64, first, n_obs, x)
    if isinstance(ctrl, PreviewLQR):
        t = ctrl.feedback_terms()
        n = t["block_indices"].shape[0] * (t["wk_A"].shape[0] + 2)
        return "preview_lqr", n, lambda g, obs64, first, n_obs, x: gr.emit_preview(g, ctrl, obs64, first, n_obs, x)
    if isinstance(ctrl, Controller):
        try:
            r = ctrl.discrete_realisation()
        except ValueError as e:
            raise NotExportable(f"{name} cannot be exported to ONNX: {e}") from None
        if not r.exact:
            raise NotExportable(f"{name}: its discrete realisation leaves out a nonlinearity; no exact graph")
        n = r.block_indices.shape[0] * r.n_states
        return name, n, lambda g, obs64, first, n_obs, x: gr.emit_realisation(g, r, obs64, first, n_obs, x)
    raise NotExportable(f"cannot export {type(ctrl).__name__}: not a baselines controller, a trained policy or a "
                        "residual of both")


# --------------------------------------------------------------------------- the learned part


def _actor(sb3_model):
    """``(layers, post)`` of an SB3 model's deterministic action: the torch layers in order, and what SB3's
    ``predict`` does after them (``"clip"``, ``"tanh_unscale"`` or ``"unscale"``)."""
    from stable_baselines3.common.torch_layers import FlattenExtractor

    pol = sb3_model.policy
    if hasattr(pol, "mlp_extractor") and hasattr(pol, "action_net"):  # PPO, A2C: ActorCriticPolicy
        fx = getattr(pol, "pi_features_extractor", pol.features_extractor)
        if not isinstance(fx, FlattenExtractor):
            raise NotExportable(f"cannot export the features extractor {type(fx).__name__} (only FlattenExtractor)")
        if pol.squash_output:
            raise NotExportable("cannot export a squashed gSDE ActorCriticPolicy")
        return list(pol.mlp_extractor.policy_net) + [pol.action_net], "clip"
    actor = getattr(pol, "actor", None)
    if actor is not None and hasattr(actor, "latent_pi") and hasattr(actor, "mu"):  # SAC
        if getattr(actor, "use_sde", False):
            raise NotExportable("cannot export a SAC actor with gSDE")
        if not isinstance(actor.features_extractor, FlattenExtractor):
            raise NotExportable("cannot export the actor's features extractor (only FlattenExtractor)")
        return list(actor.latent_pi) + [actor.mu], "tanh_unscale"
    if actor is not None and hasattr(actor, "mu"):  # TD3, DDPG: mu ends with its Tanh
        return list(actor.mu), "unscale"
    raise NotExportable(f"cannot export the policy {type(pol).__name__} (PPO/A2C, SAC and TD3 MLP policies are "
                        "supported)")


def _trained_action(g, policy: TrainedPolicy, x32: str, first: str, state_cols, state_next):
    """The float32 action of a :class:`~agents.policy.TrainedPolicy` on ``x32`` (its raw input)."""
    n_in = policy.normalizer.mean.shape[0] if policy.normalizer is not None else None
    sb3 = policy.model
    n_model = int(sb3.observation_space.shape[0])
    k = policy.frame_stack
    if n_in is not None and n_in != n_model:
        raise NotExportable(f"normalisation statistics of size {n_in} for a model input of {n_model}")
    x = x32
    if k > 1:
        n_raw = n_model // k
        start = state_cols["next"]
        hist = g.columns("state", start, start + n_raw * (k - 1))
        x, hist_next = gr.emit_frame_stack(g, x32, first, hist, n_raw, k)
        state_cols["segments"].append({"name": "frame_history", "start": start, "columns": n_raw * (k - 1),
                                       "encoding": "float32", "frames": k - 1, "newest": "last"})
        state_cols["next"] = start + n_raw * (k - 1)
        state_next.append(hist_next)
    if policy.normalizer is not None:
        x = gr.emit_normalizer(g, policy.normalizer, x)
    layers, post = _actor(sb3)
    out = gr.emit_mlp(g, layers, x)
    space = sb3.action_space
    low, high = np.asarray(space.low, np.float32), np.asarray(space.high, np.float32)
    if post == "clip":
        out = g.op("Max", out, g.const(low, np.float32))
        out = g.op("Min", out, g.const(high, np.float32))
    else:
        if post == "tanh_unscale":
            out = g.op("Tanh", out)
        # SB3's unscale_action, in float32: low + 0.5 (a + 1) (high − low)
        half = g.op("Mul", g.const(0.5, np.float32), g.op("Add", out, g.const(1.0, np.float32)))
        out = g.op("Add", g.const(low, np.float32), g.op("Mul", half, g.const(high - low, np.float32)))
    return out


# --------------------------------------------------------------------------- the whole graph


def _build(policy, n_obs: int, n_act: int, precision: str, metadata: dict):
    if precision not in gr.STATE_PRECISIONS:
        raise ValueError(f"precision must be one of {', '.join(gr.STATE_PRECISIONS)}, got {precision!r}")
    g = gr.GraphBuilder()
    flag = g.columns("state", 0, 1)
    first = g.op("Equal", flag, g.const([[0.0]], np.float32))
    ones = g.op("Add", g.op("Mul", flag, g.const(0.0, np.float32)), g.const(1.0, np.float32))
    cols = {"next": 1, "segments": [{"name": "started", "start": 0, "columns": 1, "encoding": "float32"}]}
    state_next = [ones]
    obs64 = g.cast("obs", np.float64)

    def classical(ctrl):
        kind, n, emit = _classical_part(ctrl)
        x_prev = None
        if n:
            w = 2 * n if precision == "split" else n
            start = cols["next"]
            x_prev = gr.decode_state(g, "state", start, n, precision)
            cols["segments"].append({"name": f"{kind}_state", "start": start, "columns": w, "values": n,
                                     "encoding": "float64 as float32 hi, lo" if precision == "split" else "float32"})
            cols["next"] = start + w
        a64, x_next = emit(g, obs64, first, n_obs, x_prev)
        if n:
            state_next.append(gr.encode_state(g, x_next, precision))
        return g.cast(a64, np.float32)  # Controller.predict's float32 action

    if isinstance(policy, ResidualPolicy):
        base32 = classical(policy.base)
        x32 = g.op("Concat", "obs", base32, axis=1) if policy.observe_base else "obs"
        if not isinstance(policy.model, TrainedPolicy):
            raise NotExportable(f"cannot export a residual on {type(policy.model).__name__}")
        res32 = _trained_action(g, policy.model, x32, first, cols, state_next)
        # agents.residual's combination, in float64: clip(u_base + scale clip(a, −1, 1), −1, 1)
        a = g.clip(g.cast(res32, np.float64), -1.0, 1.0)
        u = g.op("Add", g.cast(base32, np.float64), g.op("Mul", g.const(policy.scale), a))
        action = g.cast(g.clip(u, -1.0, 1.0), np.float32)
    elif isinstance(policy, TrainedPolicy):
        action = _trained_action(g, policy, "obs", first, cols, state_next)
    else:
        action = classical(policy)
    g.op("Identity", action, name="action")
    g.op("Concat", *state_next, axis=1, name="next_state") if len(state_next) > 1 else \
        g.op("Identity", state_next[0], name="next_state")
    n_state = cols["next"]
    meta = dict(metadata, format=FORMAT_VERSION, n_state=n_state, n_obs=n_obs, n_act=n_act,
                state_precision=precision, state_layout=json.dumps(cols["segments"]))
    doc = ("Inputs obs float32 [batch, n_obs] (the env's raw observation) and state float32 [batch, n_state] "
           "(zeros at an episode's start); outputs action float32 [batch, n_act] and next_state (feed back as "
           "state). See metadata_props.")
    return g.model([("obs", np.float32, ("batch", n_obs)), ("state", np.float32, ("batch", n_state))],
                   [("action", np.float32, ("batch", n_act)), ("next_state", np.float32, ("batch", n_state))],
                   meta, doc)


def _env_metadata(env_id, env, env_kwargs, design_kwargs, model_env_kwargs, observe, overrides, condition_dependent):
    from baselines.base import env_spec

    spec = env_spec(env)
    n_obs = int(env.observation_space.shape[0])
    labels = [f"{n} [{u}]" for n, u in tasks.observation_labels(spec.n_corners, spec.observe == "state")]
    n_prev = n_obs - len(labels)
    if n_prev:  # the guideway preview: per corner, the track heights 1 … N steps ahead
        per = n_prev // spec.n_corners
        corners = ["front", "rear"] if spec.n_corners == 2 else [""]
        labels += [f"preview_track_height{'_' + c if c else ''}_{i + 1} [m]" for c in corners for i in range(per)]
    return {
        "env_id": env_id,
        "env_kwargs": json.dumps(env_kwargs, sort_keys=True),
        "model_env_kwargs": json.dumps(model_env_kwargs, sort_keys=True),
        "observe": observe,
        "env_overrides": json.dumps(overrides, sort_keys=True),
        "design_config": json.dumps(design_config(env_id, design_kwargs), sort_keys=True),
        "condition_dependent": json.dumps(bool(condition_dependent)),
        "control_dt_s": repr(float(spec.control_dt_s)),
        "n_corners": str(spec.n_corners),
        "observation_labels": json.dumps(labels),
        "action_labels": json.dumps(action_labels(spec.n_corners)),
        "action_meaning": "per corner [F_cmd/F_max, u_d/F_d] in [-1, 1], the env's action (corner after corner)",
    }


def _plain_options(options: dict) -> str:
    def conv(x):
        if isinstance(x, dict):
            return {str(k): conv(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [conv(v) for v in x]
        if isinstance(x, np.generic):
            return x.item()
        return x
    return json.dumps(conv(options), sort_keys=True, default=str)


def export_policy(policy, env, env_id: str, env_kwargs: dict, design_kwargs: dict, model_env_kwargs: dict,
                  source: dict, precision: str = "split"):
    """The ONNX ModelProto of ``policy`` (a baselines controller, a TrainedPolicy or a ResidualPolicy) built
    for ``env`` (the env it runs in: ``env_id`` with ``design_kwargs``, what its design read).

    ``source`` (JSON-able) records where it came from (model path, controller name and options).
    """
    observe = getattr(policy, "observe", None) or design_kwargs.get("observe", "sensors")
    overrides = dict(getattr(policy, "env_overrides", None) or {})
    condition_dependent = not isinstance(policy, TrainedPolicy)
    meta = _env_metadata(env_id, env, env_kwargs, design_kwargs, model_env_kwargs, observe, overrides,
                         condition_dependent)
    training = getattr(policy, "training_distribution", None)
    if training is not None:
        meta["training_distribution"] = json.dumps(training, sort_keys=True)
    meta["source"] = json.dumps(source, sort_keys=True, default=str)
    meta["controller"] = repr(policy)
    n_obs = int(env.observation_space.shape[0])
    n_act = int(np.prod(env.action_space.shape))
    return _build(policy, n_obs, n_act, precision, meta)


def export_model(model_path, env_id: str | None = None, env_kwargs: dict | None = None, precision: str = "split",
                 **load_options):
    """``(ModelProto, policy)`` of a trained model zip (as :func:`agents.policy.load_policy` loads it for
    ``env_id`` / ``env_kwargs``: the residual's base is designed for that condition)."""
    env_kwargs = dict(env_kwargs or {})
    _, run_env, hp = run_config(model_path)
    policy = load_policy(model_path, env_id=env_id, env_kwargs=env_kwargs, **load_options)
    from ..distribution import RETIRED_IDS

    env_id = env_id or RETIRED_IDS.get(run_env, run_env) or hyperloop_env.POD_ID
    train_kwargs = dict((hp or {}).get("env_kwargs") or {})
    # what load_policy builds its base on (the model's observation mode and preview over the condition)
    kw = {**train_kwargs, **env_kwargs}
    kw.update({k: train_kwargs[k] for k in PREVIEW_FIELDS if k in train_kwargs})
    kw["observe"] = getattr(policy, "observe", None) or train_kwargs.get("observe", kw.get("observe", "sensors"))
    kw.update(getattr(policy, "env_overrides", None) or {})
    env = gym.make(env_id, **kw)
    try:
        source = {"kind": "model", "path": str(Path(model_path).resolve())}
        return export_policy(policy, env, env_id, env_kwargs, kw, train_kwargs, source, precision), policy
    finally:
        env.close()


def export_controller(name: str, env_id: str = hyperloop_env.POD_ID, env_kwargs: dict | None = None,
                      options: dict | None = None, precision: str = "split"):
    """``(ModelProto, controller)`` of the registered controller ``name`` (as the benchmark builds it: its
    observation mode and env overrides over ``env_kwargs``; ``options`` go to its factory)."""
    entry = plugins.controller_entry(name)
    env_kwargs = dict(env_kwargs or {})
    kw = entry.env_kwargs_for(env_kwargs)
    env = gym.make(env_id, **kw)
    try:
        ctrl = entry.factory(env, **dict(options or {}))
        if getattr(ctrl, "observe", None) is None:
            ctrl.observe = kw.get("observe", "sensors")
        if not getattr(ctrl, "env_overrides", None) and entry.env_overrides:
            ctrl.env_overrides = dict(entry.env_overrides)
        source = {"kind": "controller", "name": name, "options": json.loads(_plain_options(
            getattr(ctrl, "options", {}) or {}))}
        return export_policy(ctrl, env, env_id, env_kwargs, kw, {}, source, precision), ctrl
    finally:
        env.close()

