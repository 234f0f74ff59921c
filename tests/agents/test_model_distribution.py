"""Models know where they were trained: :mod:`agents.distribution` and what :func:`agents.policy.load_policy`
attaches (the training distribution, the out-of-distribution check and its warning)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml

import hyperloop_env  # noqa: F401  (registers the ids)
from agents import distribution as dist
from agents.distribution import (describe, out_of_distribution, resolved_env_config, training_distribution,
                                 warn_if_out_of_distribution)
from hyperloop_env.envs.config import PodConfig, QuarterConfig
from hyperloop_env.model.params import ActuatorParams, QuarterParams, VehicleParams

POD = "hyperloop_env/HyperloopPod-v1"
QUARTER = "hyperloop_env/QuarterSuspension-v1"
POD_V0 = "hyperloop_env/HyperloopPod-v0"
REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "agents" / "models" / "sac_HyperloopPod-v0"
RETIRED_REASON = "trained on hyperloop_env/HyperloopPod-v0 (retired; v1 dynamics differ)"


def one(env_kwargs=None, env_id=POD):
    """The training distribution of a run on one fixed config."""
    return training_distribution(env_id, {"env_kwargs": dict(env_kwargs or {})})


def mixture(*conditions, env_kwargs=None, **hp):
    return training_distribution(POD, {"env_kwargs": dict(env_kwargs or {}), "conditions": list(conditions), **hp})


# --------------------------------------------------------------------------- resolved_env_config


@pytest.mark.parametrize("env_id, cls", [(POD, PodConfig), (QUARTER, QuarterConfig)])
def test_resolved_config_has_every_field_with_the_defaults(env_id, cls):
    r = resolved_env_config(env_id, {})
    assert list(r) == [n for n in cls.field_names() if n != "render_mode"]
    defaults = cls()
    for name in r:
        if name not in ("actuators", "vehicle", "quarter"):
            assert r[name] == getattr(defaults, name), name
    assert r["actuators"] == "physical"
    assert json.loads(json.dumps(r)) == r


def test_resolved_config_puts_the_given_over_the_defaults_as_plain_data():
    r = resolved_env_config(POD, {"speed_m_s": np.float64(250.0), "sensor_delay_steps": np.int64(2),
                                  "speed_profile": ((0.0, 1.0), np.array([150.0, 200.0])),
                                  "render_mode": "rgb_array", "max_episode_steps": 100})
    assert r["speed_m_s"] == 250.0 and type(r["speed_m_s"]) is float
    assert r["sensor_delay_steps"] == 2 and type(r["sensor_delay_steps"]) is int
    assert r["speed_profile"] == [[0.0, 1.0], [150.0, 200.0]]
    assert "render_mode" not in r and "max_episode_steps" not in r
    assert r["scenario"] == "roughness"  # not given: the default
    assert json.loads(json.dumps(r)) == r


def test_module_prefixed_and_retired_ids_resolve_like_the_current_one():
    assert resolved_env_config("hyperloop_env:" + POD, {"speed_m_s": 90.0}) == \
        resolved_env_config(POD, {"speed_m_s": 90.0}) == resolved_env_config(POD_V0, {"speed_m_s": 90.0})


def test_parameter_dataclasses_become_full_dicts_and_presets_stay_names():
    assert resolved_env_config(POD, {"actuators": "ideal"})["actuators"] == "ideal"
    # given as the preset's fields, as an object or a partial dict: the preset's name
    assert resolved_env_config(POD, {"actuators": ActuatorParams()})["actuators"] == "physical"
    assert resolved_env_config(POD, {"actuators": {"mode": "ideal"}})["actuators"] == "ideal"
    custom = resolved_env_config(POD, {"actuators": {"physical_force_limit_N": 4000.0}})["actuators"]
    assert custom == {**dist._plain(ActuatorParams(), "a"), "physical_force_limit_N": 4000.0}
    assert resolved_env_config(POD, {"actuators": ActuatorParams(physical_force_limit_N=4000.0)})["actuators"] == custom

    assert resolved_env_config(POD, {"vehicle": VehicleParams()})["vehicle"] is None
    v = resolved_env_config(POD, {"vehicle": {"body_mass_kg": 3000.0, "corner": {"primary_mass_kg": 60.0}}})["vehicle"]
    assert v["body_mass_kg"] == 3000.0 and v["corner"]["primary_mass_kg"] == 60.0
    assert v["corner"]["levitation"]["decay_rate_per_m"] == 104.7199  # the rest: the defaults
    obj = VehicleParams(body_mass_kg=3000.0, corner=QuarterParams(primary_mass_kg=60.0))
    assert resolved_env_config(POD, {"vehicle": obj})["vehicle"] == v
    q = resolved_env_config(QUARTER, {"quarter": QuarterParams(secondary_mass_kg=1000.0), "linear": True})
    assert q["quarter"]["secondary_mass_kg"] == 1000.0 and q["linear"] is True and "vehicle" not in q


@pytest.mark.parametrize("env_id, env_kwargs, message", [
    ("CartPole-v1", {}, "not a hyperloop_env env id"),
    ("", {}, "env_id must be a non-empty string"),
    (POD, {"sped_m_s": 1.0}, r"unknown env argument\(s\) \['sped_m_s'\]"),
    (POD, {"linear": True}, r"unknown env argument\(s\) \['linear'\]"),  # a quarter argument
    (POD, [("speed_m_s", 1.0)], "env_kwargs must be a dict"),
    (POD, {"effort_weight": -1.0}, "effort_weight must be a finite number >= 0"),
    (POD, {"actuators": "strong"}, "actuators must be 'physical', 'ideal'"),
    (POD, {"actuators": {"mode": "hydraulic"}}, "actuators.mode must be"),
    (POD, {"actuators": {"force_N": 1.0}}, r"actuators: unknown field\(s\) \['force_N'\]"),
    (POD, {"vehicle": {"corner": {"nope": 1}}}, r"vehicle.corner: unknown field\(s\) \['nope'\]"),
    (POD, {"vehicle": 3}, "vehicle must be a parameter dataclass or a dict"),
    (POD, {"sensor_noise": {1.0, 2.0}}, "sensor_noise: cannot record set"),
])
def test_bad_input_raises_a_clear_error(env_id, env_kwargs, message):
    with pytest.raises(ValueError, match=message):
        resolved_env_config(env_id, env_kwargs)


# --------------------------------------------------------------------------- training_distribution


def test_a_fixed_config_is_one_condition():
    d = one({"scenario": "step_1mm"})
    assert d == {"env_id": POD, "conditions": [resolved_env_config(POD, {"scenario": "step_1mm"})], "weights": None}
    assert json.loads(json.dumps(d)) == d


def test_a_mixture_has_one_condition_each_over_env_kwargs():
    d = mixture({"speed_m_s": 50.0}, {"speed_m_s": 250.0, "scenario": "bump_5mm"},
                env_kwargs={"episode_s": 1.0}, condition_weights=[1, 3])
    assert len(d["conditions"]) == 2 and d["weights"] == [1.0, 3.0]
    assert [c["speed_m_s"] for c in d["conditions"]] == [50.0, 250.0]
    assert [c["scenario"] for c in d["conditions"]] == ["roughness", "bump_5mm"]
    assert all(c["episode_s"] == 1.0 for c in d["conditions"])


def test_a_retired_id_is_recorded_as_its_replacement():
    d = one(env_id=POD_V0)
    assert d["env_id"] == POD and d["retired_env_id"] == POD_V0


@pytest.mark.parametrize("hp, message", [
    ({"env_kwargs": {}, "conditions": []}, "conditions must be a non-empty list"),
    ({"env_kwargs": {}, "conditions": {"speed_m_s": 1.0}}, "conditions must be a non-empty list"),
    ({"env_kwargs": {}, "conditions": ["fast"]}, r"conditions\[0\] must be a dict"),
    ({"env_kwargs": {}, "conditions": [{}, {"sped": 1}]}, r"conditions\[1\]: .*unknown env argument"),
    ({"env_kwargs": {}, "condition_weights": [1.0]}, "condition_weights given without conditions"),
    ({"env_kwargs": {}, "conditions": [{}, {}], "condition_weights": [1.0]}, "a list of 2 numbers"),
    ({"env_kwargs": {}, "conditions": [{}], "condition_weights": [-1.0]}, "finite numbers >= 0"),
    ({"env_kwargs": {}, "conditions": [{}], "condition_weights": [0.0]}, "must not all be 0"),
    ({"env_kwargs": "fast"}, "env_kwargs must be a dict"),
    ("sac", "hyperparameters must be a dict"),
])
def test_bad_hyperparameters_raise(hp, message):
    with pytest.raises(ValueError, match=message):
        training_distribution(POD, hp)


# --------------------------------------------------------------------------- out_of_distribution


def test_the_training_config_is_inside_however_it_is_written():
    d = one({"actuators": "physical", "observe": "sensors", "scenario": "roughness"})
    assert out_of_distribution(d, POD, {}) == []
    assert out_of_distribution(d, POD, None) == []
    assert out_of_distribution(d, "hyperloop_env:" + POD, {"speed_m_s": 150, "actuators": ActuatorParams(),
                                                          "render_mode": "rgb_array", "max_episode_steps": 10}) == []
    assert out_of_distribution(d, POD, {"speed_m_s": 150.0 * (1 + 1e-12)}) == []  # the tolerance


def test_each_kind_of_outside_reads_clearly():
    d = one()
    assert out_of_distribution(d, POD, {"speed_m_s": 250.0}) == ["speed_m_s=250 (trained on 150)"]
    assert out_of_distribution(d, POD, {"scenario": "step_1mm"}) == ["scenario='step_1mm' (trained on 'roughness')"]
    assert out_of_distribution(d, POD, {"speed_m_s": 150.001}) == ["speed_m_s=150.001 (trained on 150)"]
    assert out_of_distribution(d, POD, {"actuators": "ideal"}) == ["actuators.mode='ideal' (trained on 'physical')"]
    assert out_of_distribution(d, POD, {"actuators": {"physical_force_limit_N": 4000.0}}) == [
        "actuators.physical_force_limit_N=4000 (trained on 5000)"]
    assert out_of_distribution(d, POD, {"vehicle": VehicleParams(body_mass_kg=3000.0)}) == [
        "vehicle.body_mass_kg=3000 (trained on 2650)"]
    assert out_of_distribution(d, POD, {"max_gap_m": 0.07}) == ["max_gap_m=0.07 (trained on None)"]
    assert out_of_distribution(d, POD, {"speed_profile": ([0.0], [150.0])}) == [
        "speed_profile=[[0], [150]] (trained on None)"]  # speed_m_s is unused under the profile
    assert out_of_distribution(d, POD, {"effort_weight": 0.1, "reward_weighting": "wk"}) == []  # reward only
    assert out_of_distribution(d, QUARTER, {}) == [f"env {QUARTER} (trained on {POD})"]


@pytest.mark.parametrize("env_kwargs, reason", [
    ({"observe": "state"}, "observe='state' (trained on 'sensors')"),
    ({"preview_s": 0.05}, "preview_s=0.05 (trained on 0)"),
    ({"sensor_noise": 10.0}, "sensor_noise=10 (trained on 1)"),
    ({"sensor_delay_steps": 1}, "sensor_delay_steps=1 (trained on 0)"),
])
def test_what_the_policy_sees_counts(env_kwargs, reason):
    assert out_of_distribution(one(), POD, env_kwargs) == [reason]


def test_fields_the_episode_does_not_use_are_skipped():
    state = one({"observe": "state"})
    assert out_of_distribution(state, POD, {"observe": "state", "sensor_noise": 10.0}) == []  # exact readings
    assert out_of_distribution(one({"sensor_noise": None}), POD, {"sensor_noise": 0.0}) == []  # both: exact
    assert out_of_distribution(one(), POD, {"preview_noise_m": 0.01}) == []  # no preview, no survey error
    preview = one({"preview_s": 0.05})
    assert out_of_distribution(preview, POD, {"preview_s": 0.05, "preview_noise_m": 0.01}) == [
        "preview_noise_m=0.01 (trained on 0)"]
    profile = one({"speed_profile": ([0.0, 1.0], [150.0, 200.0])})
    assert out_of_distribution(profile, POD, {"speed_profile": [[0, 1], [150, 200]], "speed_m_s": 99.0}) == []


def test_a_mixture_covers_the_range_of_each_number_and_each_value():
    d = mixture({"roughness_A_m": 1e-6, "speed_m_s": 50.0}, {"roughness_A_m": 2e-6, "speed_m_s": 250.0},
                {"scenario": "step_1mm"})
    assert out_of_distribution(d, POD, {"roughness_A_m": 1.5e-6, "speed_m_s": 100.0}) == []
    assert out_of_distribution(d, POD, {"scenario": "step_1mm", "speed_m_s": 250.0}) == []
    assert out_of_distribution(d, POD, {"roughness_A_m": 4e-6}) == ["roughness_A_m=4e-06 (trained on 1e-06 to 2e-06)"]
    assert out_of_distribution(d, POD, {"scenario": "bump_5mm", "speed_m_s": 300.0}) == [
        "scenario='bump_5mm' (trained on 'roughness' or 'step_1mm')", "speed_m_s=300 (trained on 50 to 250)"]


def test_a_retired_training_id_is_always_a_reason():
    d = one({"actuators": "physical"}, env_id=POD_V0)
    assert out_of_distribution(d, POD, {}) == [RETIRED_REASON]
    assert out_of_distribution(d, POD_V0, {}) == [RETIRED_REASON]  # evaluated on v0: that is v1 now
    assert out_of_distribution(d, POD, {"scenario": "bump_5mm"}) == [
        RETIRED_REASON, "scenario='bump_5mm' (trained on 'roughness')"]
    assert out_of_distribution(d, QUARTER, {}) == [RETIRED_REASON, f"env {QUARTER} (trained on {POD})"]


def test_an_unknown_distribution_says_so():
    d = dist.unknown_distribution("no run files")
    assert out_of_distribution(d, POD, {}) == ["its training configuration is unknown (no run files)"]
    assert describe(d) == "training configuration unknown (no run files)"


@pytest.mark.parametrize("record, message", [
    (None, "expected a training distribution record"),
    ({"env_id": POD}, "conditions must be a non-empty list"),
    ({"env_id": POD, "conditions": []}, "conditions must be a non-empty list"),
    ({"conditions": [{}]}, "env_id is None"),
    ({"env_id": POD, "conditions": [{}], "weights": [1, 2]}, "a list of 1 numbers"),
])
def test_a_malformed_record_raises(record, message):
    with pytest.raises(ValueError, match=message):
        out_of_distribution(record, POD, {})


def test_bad_evaluation_arguments_raise():
    with pytest.raises(ValueError, match="unknown env argument"):
        out_of_distribution(one(), POD, {"sped_m_s": 1.0})
    with pytest.raises(ValueError, match="env_kwargs must be a dict"):
        out_of_distribution(one(), QUARTER, "fast")


# --------------------------------------------------------------------------- describe


def test_describe_one_condition():
    assert describe(one()) == "HyperloopPod-v1, roughness, 150 m/s, physical actuators, sensors"
    assert describe(one({"roughness_A_m": 2e-6, "observe": "state", "actuators": "ideal"})) == \
        "HyperloopPod-v1, roughness, 150 m/s, ideal actuators, state, roughness_A_m=2e-06"
    assert describe(one({"speed_profile": ([0, 1], [150, 200])})) == \
        "HyperloopPod-v1, roughness, speed profile 150-200 m/s, physical actuators, sensors"
    assert describe(one({"linear": True}, env_id=QUARTER)) == \
        "QuarterSuspension-v1, roughness, 150 m/s, physical actuators, sensors, linear=True"
    assert describe(one(env_id=POD_V0)).startswith("HyperloopPod-v0 (retired; read as HyperloopPod-v1), roughness")
    assert describe(None) == "training configuration unknown"


def test_describe_a_mixture():
    d = mixture({"speed_m_s": 50.0}, {"speed_m_s": 250.0}, {"roughness_A_m": 4e-6}, {"scenario": "step_1mm"})
    assert describe(d) == ("HyperloopPod-v1, a mixture of 4 conditions: scenario roughness/step_1mm, "
                           "speed 50-250 m/s, roughness_A_m 1e-06 to 4e-06; physical actuators, sensors")
    w = mixture({"speed_m_s": 50.0}, {"speed_m_s": 250.0}, condition_weights=[1, 1])
    assert describe(w).startswith("HyperloopPod-v1, a mixture of 2 conditions, weighted: speed 50-250 m/s;")
    ramps = mixture({}, {"speed_profile": [[0, 5], [150, 160]]}, {"speed_profile": [[0, 5], [150, 140]]})
    assert describe(ramps) == ("HyperloopPod-v1, a mixture of 3 conditions: speed 150 m/s, 2 speed profiles; "
                               "roughness, physical actuators, sensors")


# --------------------------------------------------------------------------- the policy side


class _Model:
    """A stand-in SB3 model (predict only)."""

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros((np.asarray(obs).shape[0], 4), dtype=np.float32), state


def _policy(record, observe="sensors"):
    from agents.policy import TrainedPolicy

    return TrainedPolicy(_Model(), observe=observe, training_distribution=record, model_path="runs/x/model.zip",
                         torch_threads=None)


def test_trained_policy_checks_in_its_own_observation_mode():
    p = _policy(one({"observe": "state"}), observe="state")
    assert p.out_of_distribution(POD, {"observe": "sensors"}) == []  # the evaluator builds a state env for it
    assert p.out_of_distribution(POD, {"speed_m_s": 250.0}) == ["speed_m_s=250 (trained on 150)"]
    assert _policy(None).out_of_distribution(POD, {"speed_m_s": 250.0}) == []  # nothing known, nothing claimed


def test_residual_policy_passes_the_distribution_through():
    from agents.residual import ResidualPolicy

    inner = _policy(one())
    r = ResidualPolicy(inner, _Model(), 0.5)
    assert r.training_distribution is inner.training_distribution and r.model_path == inner.model_path
    assert r.out_of_distribution(POD, {"scenario": "step_1mm"}) == ["scenario='step_1mm' (trained on 'roughness')"]
    assert ResidualPolicy(_Model(), _Model()).out_of_distribution(POD, {"speed_m_s": 1.0}) == []


def test_warn_names_the_model_and_every_reason():
    p = _policy(one())
    with pytest.warns(UserWarning) as record:
        reasons = warn_if_out_of_distribution(p, POD, {"speed_m_s": 250.0, "scenario": "step_1mm"}, where="--eval-only")
    assert reasons == ["scenario='step_1mm' (trained on 'roughness')", "speed_m_s=250 (trained on 150)"]
    (w,) = record
    msg = str(w.message)
    assert msg.startswith("--eval-only: runs/x/model.zip is evaluated on hyperloop_env/HyperloopPod-v1 outside")
    assert all(r in msg for r in reasons) and "HyperloopPod-v1, roughness, 150 m/s" in msg
    assert w.filename == __file__  # points at the caller
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert warn_if_out_of_distribution(p, POD, {}) == []
        assert warn_if_out_of_distribution(_Model(), POD, {"speed_m_s": 250.0}) == []


# --------------------------------------------------------------------------- run files and load_policy


def _copy_run(tmp_path, env_id=POD, run_json_extra=None, config=True, run_json=True) -> Path:
    """The shipped model's files under ``tmp_path/run``, its run files rewritten for ``env_id``."""
    run = tmp_path / "run"
    run.mkdir(parents=True)
    for name in ("model.zip", "vecnormalize.pkl"):
        shutil.copy(SHIPPED / name, run / name)
    meta = json.loads((SHIPPED / "run.json").read_text())
    conf = yaml.safe_load((SHIPPED / "config.yml").read_text())
    hp = next(iter(conf.values()))
    if run_json:
        (run / "run.json").write_text(json.dumps({**meta, "env_id": env_id, **(run_json_extra or {})}))
    if config:
        (run / "config.yml").write_text(yaml.safe_dump({env_id: hp}))
    return run / "model.zip"


def test_training_distribution_of_reads_run_json_or_reconstructs(tmp_path):
    from agents.policy import training_distribution_of

    recorded = one({"scenario": "bump_5mm"})
    model = _copy_run(tmp_path / "a", run_json_extra={"training_distribution": recorded})
    assert training_distribution_of(model) == recorded
    model = _copy_run(tmp_path / "b")  # a run from before the record
    d = training_distribution_of(model)
    assert d == {**one({"actuators": "physical", "observe": "sensors", "scenario": "roughness"}), "reconstructed": True}
    model = _copy_run(tmp_path / "c", run_json_extra={"training_distribution": {"env_id": 3}})  # unreadable: rebuilt
    assert training_distribution_of(model)["reconstructed"] is True
    model = _copy_run(tmp_path / "d", config=False, run_json=False)
    assert "no readable run.json / config.yml" in training_distribution_of(model)["unknown"]


def test_the_shipped_model_is_out_of_distribution_everywhere():
    from agents.policy import load_policy, training_distribution_of

    d = training_distribution_of(SHIPPED / "model.zip")
    assert d["retired_env_id"] == POD_V0 and d["env_id"] == POD and d["reconstructed"] is True
    with pytest.warns(UserWarning) as record:
        policy = load_policy(SHIPPED / "model.zip")
    assert len(record) == 1 and RETIRED_REASON in str(record[0].message)  # one warning, not two
    assert record[0].filename == __file__
    assert policy.training_distribution == d
    assert policy.out_of_distribution(POD, {}) == [RETIRED_REASON]
    assert policy.out_of_distribution(POD, {"scenario": "step_1mm"}) == [
        RETIRED_REASON, "scenario='step_1mm' (trained on 'roughness')"]
    assert describe(policy.training_distribution) == \
        "HyperloopPod-v0 (retired; read as HyperloopPod-v1), roughness, 150 m/s, physical actuators, sensors"


def test_load_policy_warns_once_when_asked_for_another_env(tmp_path):
    from agents.policy import load_policy

    model = _copy_run(tmp_path)  # the shipped weights, as a v1 run
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        policy = load_policy(model)  # the training env: no warning
        load_policy(model, env_id=POD, env_kwargs={"scenario": "roughness"})
    assert policy.out_of_distribution(POD, {}) == []
    with pytest.warns(UserWarning) as record:
        load_policy(model, env_id=POD, env_kwargs={"speed_m_s": 250.0})
    assert len(record) == 1 and "speed_m_s=250 (trained on 150)" in str(record[0].message)
    assert str(model) in str(record[0].message)


def test_a_new_run_records_its_distribution_in_run_json(tmp_path):
    from agents.train.rundir import TOOL, update_run_json, write_config
    from hyperloop_env.utils.outdir import OutputDir

    hp = {"n_timesteps": 10, "env_kwargs": {"episode_s": 0.5, "max_episode_steps": 100}}
    with OutputDir(tmp_path / "r", TOOL) as od:
        write_config(od, "sac", POD, hp)
        update_run_json(od, algo="sac", env_id=POD, seed=0)
    meta = json.loads((tmp_path / "r" / "run.json").read_text())
    assert meta["training_distribution"] == one({"episode_s": 0.5})
    assert list(meta)[-1] == "training_distribution" and meta["algo"] == "sac"
    with OutputDir(tmp_path / "m", TOOL) as od:
        write_config(od, "sac", POD, {**hp, "conditions": [{"speed_m_s": 50.0}, {"speed_m_s": 250.0}]})
    meta = json.loads((tmp_path / "m" / "run.json").read_text())
    assert [c["speed_m_s"] for c in meta["training_distribution"]["conditions"]] == [50.0, 250.0]


def test_distribution_module_imports_no_training_library():
    """Pure: only the standard library and hyperloop_env, at the top or inside functions."""
    import ast

    tree = ast.parse((REPO / "agents" / "distribution.py").read_text())
    imported = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.level == 0}
    assert imported <= {"__future__", "dataclasses", "math", "numbers", "warnings", "collections", "hyperloop_env"}
    assert not any(isinstance(n, ast.ImportFrom) and n.level > 0 for n in ast.walk(tree))


@pytest.mark.slow
def test_train_py_writes_the_distribution_and_eval_only_warns(tmp_path):
    conf = tmp_path / "tiny.yml"
    conf.write_text(yaml.safe_dump({"env_kwargs": {"episode_s": 0.5, "max_episode_steps": 100}, "eval_freq": 0,
                                    "checkpoint_freq": 128, "n_steps": 32, "batch_size": 64, "n_epochs": 1,
                                    "policy_kwargs": "dict(net_arch=[16])",
                                    "conditions": None, "residual": False, "benchmark_suite": None,
                                    "benchmark_baselines": ["passive"]}))  # the eval-only's rows are not tested here
    train = [sys.executable, "train.py", "--no-progress"]
    subprocess.run([*train, "--algo", "ppo", "--timesteps", "64", "--config", conf, "--out", tmp_path, "--name", "ppo",
                    "--no-benchmark"], cwd=REPO, check=True, capture_output=True, timeout=300)
    meta = json.loads((tmp_path / "ppo" / "run.json").read_text())
    assert meta["training_distribution"] == one({"episode_s": 0.5, "reward_weighting": "wk"})  # ppo.yml's
    r = subprocess.run([*train, "--eval-only", str(tmp_path / "ppo" / "model.zip"),
                        "--env-kwargs", '{"speed_m_s": 250}',
                        "--eval-seeds", "1000000", "--scenarios", "roughness", "--out", tmp_path, "--name", "ev"],
                       cwd=REPO, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "outside its training distribution" in r.stderr and "speed_m_s=250 (trained on 150)" in r.stderr
