"""ONNX export (agents.export): parity with the Python controllers over whole episodes, the state's
episode-start semantics, the .onnx model loader, the refusals and the CLI's checks."""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

import hyperloop_env
from agents.export import NotExportable, OnnxPolicy, export_controller, export_model
from agents.export import __main__ as cli
from agents.export.deps import INSTALL_HINT, require_onnxruntime
from agents.export.parity import PARITY_TOLERANCE, parity
from agents.residual import ResidualPolicy
from hyperloop_env import plugins

MODELS = Path(__file__).resolve().parents[2] / "agents" / "models"
RESIDUAL = MODELS / "ppo_residual_HyperloopPod-v1" / "model.zip"
SAC = MODELS / "sac_HyperloopPod-v0" / "model.zip"
POD = hyperloop_env.POD_ID
SEED = 3_000_000  # the standard suite's nominal seeds


@pytest.fixture(scope="module", autouse=True)
def _one_thread():
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="module")
def residual_nominal():
    """The shipped default (clip(lqg + 0.1 agent)) exported for the nominal condition."""
    return export_model(RESIDUAL, POD, {})


@pytest.fixture(scope="module")
def residual_file(residual_nominal, tmp_path_factory):
    path = tmp_path_factory.mktemp("onnx") / "residual.onnx"
    path.write_bytes(residual_nominal[0].SerializeToString())
    return path


def _lockstep(proto, py, env_kwargs, steps, seeds=(SEED,), starts_at=None):
    """max |Δaction| of the graph against ``py`` on env_kwargs (py drives), with extra episode starts."""
    pol = OnnxPolicy(proto.SerializeToString())
    kw = dict(env_kwargs, observe=pol.observe, **pol.env_overrides)
    venv = gym.make_vec(POD, num_envs=len(seeds), vectorization_mode="vector_entry_point", **kw)
    worst = 0.0
    try:
        obs, _ = venv.reset(seed=list(seeds))
        start = np.ones(len(seeds), dtype=bool)
        for k in range(steps):
            if starts_at is not None and k in starts_at:
                start = start.copy()
                start[starts_at[k]] = True
            a, _ = py.predict(obs, episode_start=start)
            b, _ = pol.predict(obs, episode_start=start)
            worst = max(worst, float(np.abs(np.asarray(a) - b).max()))
            obs, _, term, trunc, _ = venv.step(a)
            start = term | trunc
    finally:
        venv.close()
    return worst


# --------------------------------------------------------------------------- parity


def test_shipped_residual_whole_episodes_batched(residual_nominal):
    py = residual_nominal[1]
    assert isinstance(py, ResidualPolicy)
    r = parity(RESIDUAL, POD, {}, "roughness", (SEED, SEED + 1), exported=residual_nominal)
    assert r.steps == 2 * 1000  # both 5-s episodes to their end
    assert r.max_abs_diff <= PARITY_TOLERANCE


def test_shipped_residual_other_condition_and_the_check_has_power(residual_nominal):
    kw = {"sensor_delay_steps": 1}
    exported = export_model(RESIDUAL, POD, kw)
    r = parity(RESIDUAL, POD, kw, "bump_5mm", (3_010_000,), exported=exported, episode_steps=300)
    assert r.max_abs_diff <= PARITY_TOLERANCE
    # the graph is designed for its condition: against the zip loaded for another (its LQG designed without the
    # delay) on the same observations it is not within the tolerance: the comparison can fail
    assert _lockstep(exported[0], residual_nominal[1], kw, 200) > 1e-3


@pytest.mark.parametrize("name, kw", [("lqg", {}), ("lead_pd", {}), ("passive", {}), ("lqr", {"observe": "state"})])
def test_classical_whole_episode(name, kw):
    r = parity(name, POD, {k: v for k, v in kw.items() if k != "observe"}, "roughness", (SEED,))
    assert r.steps == 1000
    assert r.max_abs_diff <= PARITY_TOLERANCE, r


def test_float64_state_is_needed_for_the_kalman_filter():
    """LQG with ideal actuators: a float32-rounded filter state leaves the 1e-5 parity within one episode; the
    default split (float64 in two float32) stays within it."""
    kw = {"actuators": "ideal"}
    split = parity("lqg", POD, kw, "roughness", (SEED,))
    f32 = parity("lqg", POD, kw, "roughness", (SEED,), precision="float32")
    assert split.max_abs_diff <= PARITY_TOLERANCE
    assert f32.max_abs_diff > 10 * PARITY_TOLERANCE
    assert f32.n_state == (split.n_state - 1) // 2 + 1


def test_sac_short_episode():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # trained on the retired v0
        r = parity(SAC, POD, {}, "roughness", (SEED,), episode_steps=200)
    assert r.max_abs_diff <= PARITY_TOLERANCE
    assert r.n_state == 1  # no history, no base: only the started flag


def test_episode_start_resets_one_row_and_lqr_initial_state():
    """Restarting one env mid-batch: the graph's zeroed row reproduces the controller's restart (the LQR's Wk
    state starts from the first ż_s, not from zero: the started flag puts it there)."""
    proto, py = export_controller("lqr", POD, {})
    assert _lockstep(proto, py, {}, 150, seeds=(SEED, SEED + 1), starts_at={60: 1, 100: 0}) <= PARITY_TOLERANCE


# --------------------------------------------------------------------------- the graph


def test_signature_and_metadata(residual_nominal):
    import onnx

    proto, py = residual_nominal
    onnx.checker.check_model(proto, full_check=True)
    ins = {i.name: [d.dim_param or d.dim_value for d in i.type.tensor_type.shape.dim] for i in proto.graph.input}
    outs = {o.name: [d.dim_param or d.dim_value for d in o.type.tensor_type.shape.dim] for o in proto.graph.output}
    meta = {p.key: p.value for p in proto.metadata_props}
    n_state = int(meta["n_state"])
    assert ins == {"obs": ["batch", 16], "state": ["batch", n_state]}
    assert outs == {"action": ["batch", 4], "next_state": ["batch", n_state]}
    assert all(i.type.tensor_type.elem_type == onnx.TensorProto.FLOAT for i in proto.graph.input)
    assert float(meta["control_dt_s"]) == 0.005
    assert meta["env_id"] == POD and meta["observe"] == "sensors"
    assert len(json.loads(meta["observation_labels"])) == 16 and len(json.loads(meta["action_labels"])) == 4
    layout = json.loads(meta["state_layout"])
    assert layout[0]["name"] == "started" and sum(s["columns"] for s in layout) == n_state
    # the LQG's state: per corner its estimates and its previous (clipped) action, float64 kept as two float32
    n = 2 * (py.base.kalman.A.shape[0] + 2)
    assert layout[1]["values"] == n and layout[1]["columns"] == 2 * n and n_state == 1 + 2 * n


def test_mpc_refused():
    with pytest.raises(NotExportable, match="OSQP"):
        export_controller("mpc", POD, {})


def test_realisation_reproduces_lqg_with_ideal_actuators():
    """baselines' DiscreteRealisation (the Lur'e form the other analyses use) is the LQG's own recursion."""
    env = gym.make(POD, actuators="ideal")
    ctrl = plugins.make_controller("lqg", env)
    r = ctrl.discrete_realisation()
    assert r.exact and r.n_states == ctrl.kalman.A.shape[0] + 2
    obs, _ = env.reset(seed=SEED)
    x = None
    for k in range(200):
        a, _ = ctrl.predict(obs, episode_start=k == 0)
        m = obs.astype(np.float64)[r.block_indices] @ r.measurement_matrix.T
        x = m @ r.initial.T if x is None else x
        u = np.clip(x @ r.C.T + m @ r.D.T, -1, 1)
        x = x @ r.A.T + m @ r.B.T + u @ r.F.T
        assert np.abs(u.reshape(-1) - a).max() < 1e-6
        obs, *_ = env.step(a)
    # and with the physical damper it says it is only the linear part
    assert not plugins.make_controller("lqg", gym.make(POD)).discrete_realisation().exact


# --------------------------------------------------------------------------- the loader


def test_plugin_dispatch_by_suffix(residual_file, tmp_path):
    pol = plugins.load_model(residual_file, env_id=POD, env_kwargs={})
    assert isinstance(pol, OnnxPolicy) and pol.observe == "sensors"
    assert pol.out_of_distribution(POD, {}) == []
    assert isinstance(plugins.load_model(RESIDUAL, env_id=POD, env_kwargs={}), ResidualPolicy)
    other = tmp_path / "model.pt"
    other.write_bytes(b"x")
    with pytest.raises(ValueError, match=r"\.pt"):
        plugins.load_model(other, env_id=POD, env_kwargs={})


def test_loader_checks_the_env(residual_file):
    with pytest.warns(UserWarning, match="speed_m_s"):
        pol = plugins.load_model(residual_file, env_id=POD, env_kwargs={"speed_m_s": 50.0})
    assert any("exported for" in r for r in pol.out_of_distribution(POD, {"speed_m_s": 50.0}))
    assert pol.design_mismatch(POD, {"scenario": "bump_5mm", "episode_s": 2.0}) == []  # the track is not the design
    with pytest.raises(ValueError, match="exported for"):
        plugins.load_model(residual_file, env_id=hyperloop_env.QUARTER_ID, env_kwargs={})


def test_missing_runtime_named(monkeypatch):
    monkeypatch.setitem(sys.modules, "onnxruntime", None)
    with pytest.raises(ImportError, match=r"hyperloop_env\[export\]"):
        require_onnxruntime()
    assert "hyperloop_env[export]" in INSTALL_HINT


# --------------------------------------------------------------------------- the CLI


def _cli(argv, capsys):
    try:
        rc = cli.main(argv)
    except SystemExit as e:
        rc = e.code
    return rc, capsys.readouterr()


@pytest.mark.parametrize("argv, needle", [
    (["missing.zip", "--out", "x.onnx"], "not found"),
    ([str(RESIDUAL.with_name("config.yml")), "--out", "x.onnx"], "not a model zip"),
    (["--controller", "lqg", "--out", "x.txt"], ".onnx"),
    (["--controller", "nope", "--out", "x.onnx"], "unknown controller 'nope'"),
    (["--controller", "mpc", "--out", "x.onnx"], "OSQP"),
    (["--controller", "lqg"], "--out"),
    (["--controller", "lqg", "--env-kwargs", "[1]", "--out", "x.onnx"], "JSON object"),
    (["--controller", "lqg", "--env-kwargs", '{"bogus": 1}', "--out", "x.onnx"], "bogus"),
    (["--latency", "missing.onnx"], "not found"),
    ([], "give one of"),
])
def test_cli_refuses_bad_input(argv, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out = _cli(argv, capsys)
    assert rc == 2
    assert needle in out.err
    assert not (tmp_path / "x.onnx").exists()


def test_cli_export_then_latency_and_no_silent_overwrite(capsys, tmp_path):
    out = tmp_path / "lead_pd.onnx"
    rc, o = _cli(["--controller", "lead_pd", "--out", str(out)], capsys)
    assert rc == 0 and out.is_file() and "n_state=17" in o.out
    before = out.read_bytes()
    rc, o = _cli(["--controller", "lead", "--out", str(out)], capsys)
    assert rc == 2 and "--overwrite" in o.err and out.read_bytes() == before
    rc, o = _cli(["--latency", str(out), "--steps", "50"], capsys)
    assert rc == 0 and "p99" in o.out and "5 ms" in o.out


class _Spaces(gym.Env):
    """Only spaces: what SB3 needs to build an (untrained) policy of a given input size."""

    def __init__(self, n_in):
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (n_in,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)


@pytest.mark.parametrize("frame_stack, observe_base", [(3, False), (1, True)])
def test_history_and_observed_base(frame_stack, observe_base):
    """A model with a frame history (the history in the state), and a residual that observes its base's action."""
    from stable_baselines3 import PPO

    from agents.export import export_policy
    from agents.policy import ObsNormalizer, TrainedPolicy

    n_in = (16 + 4 * observe_base) * frame_stack
    rng = np.random.default_rng(0)
    model = PPO("MlpPolicy", _Spaces(n_in), seed=0, device="cpu", policy_kwargs={"net_arch": [32]})
    norm = ObsNormalizer(rng.normal(0, 0.1, n_in), rng.uniform(0.01, 1.0, n_in), clip_obs=5.0)
    pol = TrainedPolicy(model, norm, frame_stack, observe="sensors")
    env = gym.make(POD)
    if observe_base:
        pol = ResidualPolicy(pol, plugins.make_controller("lead_pd", env), 0.3, observe_base=True)
    proto = export_policy(pol, env, POD, {}, {"observe": "sensors"}, {}, {"kind": "test"})
    layout = json.loads({p.key: p.value for p in proto.metadata_props}["state_layout"])
    if frame_stack > 1:
        assert layout[1] == {"name": "frame_history", "start": 1, "columns": 32, "encoding": "float32", "frames": 2,
                             "newest": "last"}
    assert _lockstep(proto, pol, {}, 120, seeds=(SEED, SEED + 1), starts_at={50: 0}) <= PARITY_TOLERANCE
