"""Where a model was trained, and whether an evaluation lies there.

A training run records its *training distribution* in ``run.json``
(``"training_distribution"``)::

    {"env_id": "hyperloop_env/HyperloopPod-v1",
     "conditions": [{<every env argument, resolved>}, ...],   # one per training condition
     "weights": None | [w, ...]}                              # how often each was drawn (None: equally)

A run on one fixed env configuration has one condition; a run on a mixture of conditions
(the hyperparameter ``conditions``: a list of env-argument dicts, each over ``env_kwargs``)
has one per condition. Optional keys: ``"retired_env_id"`` (the run was trained on a retired
id, here replaced by ``env_id``: itself a reason, the dynamics differ), ``"reconstructed": true``
(rebuilt from the run's ``config.yml`` for a run that predates the record) and ``"unknown"``
(why nothing is known: no run files beside the model; then ``conditions`` is empty).

:func:`out_of_distribution` says why an evaluation config lies outside a record (an empty
list: inside), :func:`describe` writes a record as one line for reports, and
:func:`warn_if_out_of_distribution` warns about a loaded policy. The rule, field by field
over :func:`resolved_env_config` (the parameter dataclasses ``actuators``, ``vehicle`` and
``quarter`` compared field by field too, as ``actuators.physical_force_limit_N``):

* a different env id is outside;
* a number is inside when within [min, max] over the conditions (relative tolerance 1e-9);
* anything else (strings, booleans, None, lists) is inside when equal to one condition's value;
* a field the episode does not use is skipped: ``render_mode``; the reward's and the cost's
  weights (:data:`REWARD_FIELDS`: the policy never sees them); ``speed_m_s`` under a speed
  profile; ``sensor_noise`` with exact state observations; ``preview_noise_m`` without preview.
  The fields that change only what the policy sees (``observe``, ``preview_s``, ``sensor_noise``,
  ``sensor_delay_steps``, ``preview_noise_m``) do count: the model was fitted to those readings.

Pure: no Stable-Baselines3 or torch here (only :mod:`hyperloop_env`'s config dataclasses).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import warnings
from collections.abc import Mapping, Sequence

__all__ = ["RETIRED_IDS", "OBSERVATION_FIELDS", "IGNORED_FIELDS", "REWARD_FIELDS", "resolved_env_config", "training_distribution",
           "unknown_distribution", "check_distribution", "check_weights", "out_of_distribution", "describe",
           "warn_if_out_of_distribution"]

#: env ids of earlier releases and the id that replaced each (a model trained there is evaluated on it, warned)
RETIRED_IDS = {"hyperloop_env/HyperloopPod-v0": "hyperloop_env/HyperloopPod-v1",
               "hyperloop_env/QuarterSuspension-v0": "hyperloop_env/QuarterSuspension-v1"}

#: env arguments that change only what the policy observes (not the dynamics); they count
OBSERVATION_FIELDS = ("observe", "preview_s", "sensor_noise", "sensor_delay_steps", "preview_noise_m")
#: env arguments that do not affect the episode: dropped from the resolved config
IGNORED_FIELDS = ("render_mode",)
#: env arguments that shape only the reward and the cost signal, which a trained policy never sees: recorded,
#: but not compared (a model trained on the Wk-weighted comfort term is not out of distribution on an env
#: whose reward is unweighted: its observations and dynamics are the same)
REWARD_FIELDS = ("reward_weighting", "acc_ref_m_s2", "effort_weight", "travel_weight", "gap_weight",
                 "damper_weight", "termination_penalty", "cost_travel_m", "cost_gap_deviation_m")
#: keywords of ``gymnasium.make`` itself (wrappers, not env arguments) that ``env_kwargs`` may hold: dropped
_MAKE_KWARGS = ("max_episode_steps", "disable_env_checker")
#: the env arguments that hold a parameter dataclass (compared field by field)
_PARAM_FIELDS = ("actuators", "vehicle", "quarter")
_REL_TOL = 1e-9


# --------------------------------------------------------------------------- env ids and their configs


def _canonical_id(env_id) -> str:
    """``env_id`` without a ``module:`` prefix (``"hyperloop_env:hyperloop_env/HyperloopPod-v1"``)."""
    if not isinstance(env_id, str) or not env_id:
        raise ValueError(f"env_id must be a non-empty string, got {env_id!r}")
    return env_id.split(":", 1)[1] if ":" in env_id else env_id


def _config_class(env_id: str):
    """The config dataclass of a current hyperloop_env id (ValueError for any other id)."""
    import hyperloop_env
    from hyperloop_env.envs.config import PodConfig, QuarterConfig

    classes = {hyperloop_env.POD_ID: PodConfig, hyperloop_env.QUARTER_ID: QuarterConfig}
    try:
        return classes[env_id]
    except KeyError:
        raise ValueError(f"{env_id!r} is not a hyperloop_env env id; known: {', '.join(classes)} "
                         f"(retired: {', '.join(RETIRED_IDS)})") from None


def _short(env_id) -> str:
    return str(env_id).rsplit("/", 1)[-1]


# --------------------------------------------------------------------------- resolving a config


def _plain(value, where: str):
    """``value`` as plain JSON-able data (dataclasses and mappings -> dicts, sequences -> lists)."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name), f"{where}.{f.name}") for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {str(k): _plain(v, f"{where}.{k}") for k, v in value.items()}
    if hasattr(value, "tolist") and not isinstance(value, (bytes, bytearray)):  # numpy arrays and scalars
        return _plain(value.tolist(), where)
    if isinstance(value, Sequence) and not isinstance(value, (bytes, bytearray)):
        return [_plain(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if callable(value):  # a speed profile given as a function: recorded by name (no two functions compare equal)
        name = getattr(value, "__qualname__", None) or type(value).__name__
        return f"<callable {getattr(value, '__module__', '?')}.{name}>"
    raise ValueError(f"{where}: cannot record {type(value).__name__} {value!r} (expected numbers, strings, "
                     "lists, dicts or parameter dataclasses)")


def _merged(defaults: dict, given, where: str) -> dict:
    """``given`` (a dict or a dataclass, partial) over ``defaults`` (a full plain dict), recursively."""
    if dataclasses.is_dataclass(given) and not isinstance(given, type):
        given = {f.name: getattr(given, f.name) for f in dataclasses.fields(given)}
    if not isinstance(given, Mapping):
        raise ValueError(f"{where} must be a parameter dataclass or a dict of its fields, got {given!r}")
    unknown = sorted(set(map(str, given)) - set(defaults))
    if unknown:
        raise ValueError(f"{where}: unknown field(s) {unknown}; accepted: {sorted(defaults)}")
    out = dict(defaults)
    for k, v in given.items():
        k = str(k)
        if isinstance(defaults[k], dict) and v is not None:
            out[k] = _merged(defaults[k], v, f"{where}.{k}")
        else:
            out[k] = _plain(v, f"{where}.{k}")
    return out


def _param_defaults(name: str, value=None) -> dict:
    """The full field dict of parameter argument ``name`` by default (``actuators``: of the preset ``value``)."""
    from hyperloop_env.model.params import ActuatorParams, QuarterParams, VehicleParams

    if name == "actuators":
        mode = value if isinstance(value, str) else "physical"
        return _plain(ActuatorParams(mode=mode), "actuators")
    return _plain({"vehicle": VehicleParams, "quarter": QuarterParams}[name](), name)


def _resolve_param(name: str, value):
    """A parameter argument as recorded: a preset name / None when it equals one, else its full field dict."""
    if name == "actuators":
        if isinstance(value, str):
            if value not in ("physical", "ideal"):
                raise ValueError(f"actuators must be 'physical', 'ideal', ActuatorParams or a dict of its fields, "
                                 f"got {value!r}")
            return value
        mode = value.get("mode", "physical") if isinstance(value, Mapping) else getattr(value, "mode", "physical")
        if mode not in ("physical", "ideal"):
            raise ValueError(f"actuators.mode must be 'physical' or 'ideal', got {mode!r}")
        full = _merged(_param_defaults("actuators", mode), value, "actuators")
        return mode if full == _param_defaults("actuators", mode) else full
    if value is None:
        return None
    full = _merged(_param_defaults(name), value, name)
    return None if full == _param_defaults(name) else full


def resolved_env_config(env_id: str, env_kwargs: Mapping | None = None) -> dict:
    """Every argument of ``env_id``'s config, the given ``env_kwargs`` over the defaults, as plain data.

    Parameters
    ----------
    env_id : str
        A hyperloop_env id (a retired one is read as the id that replaced it).
    env_kwargs : mapping or None
        Env arguments (``gym.make``'s keywords ``max_episode_steps`` and
        ``disable_env_checker`` are accepted and dropped).

    Returns
    -------
    dict
        Field name -> JSON-able value, in the config's declaration order, ``render_mode``
        dropped. ``actuators`` is ``"physical"`` / ``"ideal"`` when it equals that preset, else the
        full ActuatorParams field dict; ``vehicle`` / ``quarter`` None for the defaults, else their
        full (nested) field dicts; a ``speed_profile`` lists of lists.

    Raises ValueError for an unknown env id, an unknown argument or a value the config rejects.
    """
    env_id = _canonical_id(env_id)
    cls = _config_class(RETIRED_IDS.get(env_id, env_id))
    if env_kwargs is None:
        env_kwargs = {}
    if not isinstance(env_kwargs, Mapping):
        raise ValueError(f"env_kwargs must be a dict of env arguments, got {env_kwargs!r}")
    names = cls.field_names()
    given = {str(k): v for k, v in env_kwargs.items() if k not in _MAKE_KWARGS}
    unknown = sorted(set(given) - set(names))
    if unknown:
        raise ValueError(f"{env_id}: unknown env argument(s) {unknown}; accepted: {sorted(names)}")
    try:
        cfg = cls(**given)  # the config's own checks (reward weights, limits)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{env_id}: {e}") from None
    out = {}
    for name in names:
        if name in IGNORED_FIELDS:
            continue
        value = getattr(cfg, name)
        out[name] = _resolve_param(name, value) if name in _PARAM_FIELDS else _plain(value, name)
    return out


# --------------------------------------------------------------------------- the record


def check_weights(weights, n: int):
    """``weights`` as a list of ``n`` floats >= 0, not all 0 (None stays None); ValueError otherwise."""
    if weights is None:
        return None
    if isinstance(weights, (str, bytes, Mapping)) or not isinstance(weights, Sequence) or len(weights) != n:
        raise ValueError(f"condition_weights must be a list of {n} numbers (one per condition), got {weights!r}")
    out = []
    for w in weights:
        if isinstance(w, bool) or not isinstance(w, numbers.Real) or not math.isfinite(w) or w < 0:
            raise ValueError(f"condition_weights must be finite numbers >= 0, got {weights!r}")
        out.append(float(w))
    if not sum(out) > 0:
        raise ValueError(f"condition_weights must not all be 0, got {weights!r}")
    return out


def training_distribution(env_id: str, hp: Mapping) -> dict:
    """The training distribution of a run on ``env_id`` with the resolved hyperparameters ``hp``.

    ``hp["env_kwargs"]`` is the env of every condition; ``hp.get("conditions")`` is None (one
    condition: that env) or a non-empty list of env-argument dicts, each applied over
    ``env_kwargs`` (a mixture); ``hp.get("condition_weights")`` optionally weighs them. A retired
    ``env_id`` is recorded as the id that replaced it, with ``"retired_env_id"``.

    Raises ValueError (naming the condition) for anything :func:`resolved_env_config` rejects.
    """
    if not isinstance(hp, Mapping):
        raise ValueError(f"hyperparameters must be a dict, got {hp!r}")
    env_id = _canonical_id(env_id)
    current = RETIRED_IDS.get(env_id, env_id)
    base = hp.get("env_kwargs") or {}
    if not isinstance(base, Mapping):
        raise ValueError(f"env_kwargs must be a dict of env arguments, got {base!r}")
    conditions = hp.get("conditions")
    if conditions is None:
        if hp.get("condition_weights") is not None:
            raise ValueError("condition_weights given without conditions")
        resolved = [resolved_env_config(current, base)]
    else:
        if isinstance(conditions, (str, bytes, Mapping)) or not isinstance(conditions, Sequence) or not conditions:
            raise ValueError(f"conditions must be a non-empty list of env-argument dicts, got {conditions!r}")
        resolved = []
        for i, c in enumerate(conditions):
            if not isinstance(c, Mapping):
                raise ValueError(f"conditions[{i}] must be a dict of env arguments, got {c!r}")
            try:
                resolved.append(resolved_env_config(current, {**base, **c}))
            except ValueError as e:
                raise ValueError(f"conditions[{i}]: {e}") from None
    out = {"env_id": current, "conditions": resolved,
           "weights": check_weights(hp.get("condition_weights"), len(resolved))}
    if current != env_id:
        out["retired_env_id"] = env_id
    return out


def unknown_distribution(why: str) -> dict:
    """The record of a model whose training configuration is not known (``why``: e.g. no run files)."""
    return {"env_id": None, "conditions": [], "weights": None, "unknown": str(why)}


def check_distribution(distribution) -> dict:
    """``distribution`` if it is a training-distribution record (ValueError saying what is wrong otherwise)."""
    what = "a training distribution record ({'env_id': ..., 'conditions': [...], 'weights': ...})"
    if not isinstance(distribution, Mapping):
        raise ValueError(f"expected {what}, got {distribution!r}")
    if distribution.get("unknown") is not None:
        return dict(distribution)
    if not isinstance(distribution.get("env_id"), str):
        raise ValueError(f"expected {what}: env_id is {distribution.get('env_id')!r}")
    conditions = distribution.get("conditions")
    if not isinstance(conditions, list) or not conditions or not all(isinstance(c, Mapping) for c in conditions):
        raise ValueError(f"expected {what}: conditions must be a non-empty list of dicts, got {conditions!r}")
    check_weights(distribution.get("weights"), len(conditions))
    return dict(distribution)


# --------------------------------------------------------------------------- comparing


def _flat(prefix: str, d: dict, out: dict):
    for k, v in d.items():
        if isinstance(v, dict):
            _flat(f"{prefix}.{k}", v, out)
        else:
            out[f"{prefix}.{k}"] = v


def _leaves(config: Mapping) -> dict:
    """A resolved config as the values that are compared: parameters expanded, unused fields left out."""
    out = {}
    for name, value in config.items():
        if name in IGNORED_FIELDS or name in REWARD_FIELDS:
            continue
        if name in _PARAM_FIELDS:
            full = value if isinstance(value, dict) else _param_defaults(name, value)
            _flat(name, full, out)
        else:
            out[name] = value
    if out.get("speed_profile") is not None:
        out.pop("speed_m_s", None)  # the profile sets the speed
    if out.get("observe") == "state":
        out.pop("sensor_noise", None)  # state observations are exact
    elif out.get("sensor_noise", 0) is None:
        out["sensor_noise"] = 0.0  # None and 0 both mean exact readings
    if not out.get("preview_s"):
        out.pop("preview_noise_m", None)  # no preview, no survey error
    return out


def _is_number(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def _fmt(x) -> str:
    if _is_number(x):
        return f"{x:g}" if isinstance(x, float) else str(x)
    if isinstance(x, list):  # a speed profile or per-channel noise: short numbers
        return "[" + ", ".join(_fmt(v) for v in x) + "]"
    return repr(x)


def _inside_range(x: float, lo: float, hi: float) -> bool:
    return lo <= x <= hi or math.isclose(x, lo, rel_tol=_REL_TOL) or math.isclose(x, hi, rel_tol=_REL_TOL)


def _distinct(values: list) -> list:
    out = []
    for v in values:
        if v not in out:
            out.append(v)
    return out


def _trained_on(values: list) -> str:
    if all(_is_number(v) for v in values):
        lo, hi = min(values), max(values)
        return _fmt(lo) if lo == hi else f"{_fmt(lo)} to {_fmt(hi)}"
    shown = _distinct(values)
    more = f" or {len(shown) - 5} more" if len(shown) > 5 else ""
    return " or ".join(_fmt(v) for v in shown[:5]) + more


def out_of_distribution(distribution: Mapping, env_id: str, env_kwargs: Mapping | None = None) -> list[str]:
    """Why an evaluation on ``env_id`` with ``env_kwargs`` lies outside ``distribution`` ([]: inside).

    ``env_kwargs`` are the evaluation env's arguments over the env's defaults (as ``gym.make``
    takes them). Reasons read like ``"speed_m_s=250 (trained on 150)"`` or
    ``"roughness_A_m=4e-06 (trained on 1e-06 to 2e-06)"``; a model trained on a retired id
    always has the reason ``"trained on <old id> (retired; v1 dynamics differ)"``.

    Raises ValueError for a malformed record, or env arguments the env's config rejects.
    """
    distribution = check_distribution(distribution)
    if distribution.get("unknown") is not None:
        return [f"its training configuration is unknown ({distribution['unknown']})"]
    reasons = []
    trained_id = distribution["env_id"]
    if distribution.get("retired_env_id"):
        version = trained_id.rsplit("-", 1)[-1]
        reasons.append(f"trained on {distribution['retired_env_id']} (retired; {version} dynamics differ)")
    eval_id = _canonical_id(env_id)
    eval_id = RETIRED_IDS.get(eval_id, eval_id)
    if eval_id != trained_id:
        if env_kwargs is not None and not isinstance(env_kwargs, Mapping):
            raise ValueError(f"env_kwargs must be a dict of env arguments, got {env_kwargs!r}")
        return reasons + [f"env {eval_id} (trained on {trained_id})"]
    evaluated = _leaves(resolved_env_config(eval_id, env_kwargs))
    trained = [_leaves(c) for c in distribution["conditions"]]
    for name, value in evaluated.items():
        values = [t[name] for t in trained if name in t]
        if not values:
            continue  # unused in every condition (a speed profile instead of a speed): another field says so
        if _is_number(value) and all(_is_number(v) for v in values):
            inside = _inside_range(value, min(values), max(values))
        else:
            inside = value in values
        if not inside:
            reasons.append(f"{name}={_fmt(value)} (trained on {_trained_on(values)})")
    return reasons


# --------------------------------------------------------------------------- describing and warning


def _speed(leaves: Mapping) -> str:
    profile = leaves.get("speed_profile")
    if profile is None:
        return f"{_fmt(leaves.get('speed_m_s'))} m/s"
    try:
        speeds = [float(v) for v in profile[1]]
        return f"speed profile {min(speeds):g}-{max(speeds):g} m/s"
    except (TypeError, ValueError, IndexError):
        return "speed profile"


#: the fields every description names (in this order); others are named when they differ from the default
_BASICS = ("scenario", "speed", "actuators", "observe")


def _basic(key: str, leaves: Mapping) -> str:
    if key == "speed":
        return _speed(leaves)
    if key == "actuators":
        return f"{leaves.get('actuators.mode')} actuators"
    return str(leaves.get(key))


def _basic_keys(key: str) -> tuple:
    return {"speed": ("speed_m_s", "speed_profile"), "actuators": ("actuators.mode",)}.get(key, (key,))


def describe(distribution: Mapping | None) -> str:
    """A training distribution in one line, for reports.

    ``"HyperloopPod-v1, roughness, 150 m/s, physical actuators, sensors"`` (and any other
    argument that differs from the default), or for a mixture ``"HyperloopPod-v1, a mixture of
    14 conditions: scenario roughness/step_1mm, speed 50-250 m/s, ...; physical actuators, sensors"``
    (what varies over the conditions, then what they share).
    """
    if distribution is None:
        return "training configuration unknown"
    distribution = check_distribution(distribution)
    if distribution.get("unknown") is not None:
        return f"training configuration unknown ({distribution['unknown']})"
    env_id = distribution["env_id"]
    head = _short(env_id)
    if distribution.get("retired_env_id"):
        head = f"{_short(distribution['retired_env_id'])} (retired; read as {_short(env_id)})"
    default = _leaves(resolved_env_config(env_id, {}))
    conds = [_leaves(c) for c in distribution["conditions"]]
    names = _distinct([k for c in conds for k in c])
    varying = [k for k in names if len(_distinct([c[k] for c in conds if k in c])) > 1]
    if "speed_profile" in varying and "speed_m_s" not in varying and any("speed_m_s" in c for c in conds):
        varying.append("speed_m_s")  # some conditions at a constant speed, some on profiles: name both
    order = [f for key in _BASICS for f in _basic_keys(key)]
    varying.sort(key=lambda k: order.index(k) if k in order else len(order))  # the basics first, stable
    parts = []
    if varying:
        spread = []
        for k in varying:
            values = [c[k] for c in conds if k in c]
            if k == "speed_profile":
                profiles = [v for v in _distinct(values) if v is not None]
                spread.append(f"{len(profiles)} speed profile{'s' if len(profiles) > 1 else ''}")
            elif values and all(_is_number(v) for v in values):
                lo, hi = _fmt(min(values)), _fmt(max(values))
                if k == "speed_m_s":
                    spread.append(f"speed {lo} m/s" if lo == hi else f"speed {lo}-{hi} m/s")
                else:
                    spread.append(f"{k} {lo} to {hi}")
            else:
                spread.append(f"{k} " + "/".join(_fmt(v) if not isinstance(v, str) else v for v in _distinct(values)))
        weighted = ", weighted" if distribution.get("weights") is not None else ""
        head += f", a mixture of {len(conds)} conditions{weighted}: " + ", ".join(spread) + ";"
    first = conds[0]
    basic_fields = set()
    for key in _BASICS:
        fields = _basic_keys(key)
        basic_fields.update(fields)
        if not any(f in varying for f in fields):
            parts.append(_basic(key, first))
    for k in names:
        if k in basic_fields or k in varying or k.startswith("actuators.") and "actuators.mode" in varying:
            continue
        if k in first and first[k] != default.get(k, object()):
            parts.append(f"{k}={_fmt(first[k])}")
    return head + (" " if varying else ", ") + ", ".join(parts) if parts else head.rstrip(";")


def warn_if_out_of_distribution(policy, env_id: str, env_kwargs: Mapping | None = None, where: str = "",
                                stacklevel: int = 2) -> list[str]:
    """Warn (``UserWarning``) when ``policy`` is evaluated outside its training distribution.

    ``policy`` is anything with ``out_of_distribution(env_id, env_kwargs)`` (a policy from
    :func:`agents.policy.load_policy`); one without it is not warned about. The warning names the
    model (its ``model_path``), what it was trained on (:func:`describe`) and every reason;
    ``where`` (e.g. ``"--eval-only"``) prefixes it; ``stacklevel`` as :func:`warnings.warn`'s, here
    (2: the line that called this function). Returns the reasons ([]: inside, no warning).
    """
    check = getattr(policy, "out_of_distribution", None)
    if not callable(check):
        return []
    reasons = list(check(env_id, env_kwargs))
    if reasons:
        name = getattr(policy, "model_path", None) or type(policy).__name__
        trained = describe(getattr(policy, "training_distribution", None))
        prefix = f"{where}: " if where else ""
        warnings.warn(f"{prefix}{name} is evaluated on {_canonical_id(env_id)} outside its training distribution "
                      f"(trained on {trained}): " + "; ".join(reasons), UserWarning, stacklevel=stacklevel)
    return reasons
