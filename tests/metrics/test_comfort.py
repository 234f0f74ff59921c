"""EN 12299 continuous comfort (criteria.continuous_comfort) and the evaluator's Wb and cost metrics.

The evaluator tests drive ``evaluation._rollout_vec`` with a small fake vector env, so they
run in milliseconds and do not depend on the pod env (nor on whether it provides a cost yet).
"""

import json
import math

import numpy as np
import pytest

from hyperloop_env.metrics import criteria
from hyperloop_env.metrics import evaluation
from hyperloop_env.benchmark import report

# |Wb| at 10^0.9 = 7.943 Hz: 1.026 (ISO 8041-1 Table B.1, n = 9; tests/metrics/test_criteria.py).
F_TONE_HZ = 10**0.9
WB_AT_TONE = 1.026


def _tone(amplitude, f_hz, fs, duration_s, t0_s=0.0):
    t = t0_s + np.arange(int(round(duration_s * fs))) / fs
    return amplitude * np.sin(2 * np.pi * f_hz * t)


# --- criteria.continuous_comfort ---------------------------------------------


@pytest.mark.parametrize("fs, rel", [(1000.0, 0.004), (200.0, 0.006)])
def test_continuous_comfort_of_a_sine(fs, rel):
    # C_Cz of a steady sine a·sin(2πft) is a/√2 · |Wb(f)|: 0.5/√2 · 1.026 = 0.3627 m/s².
    # Tolerance: the table's 4 figures (0.05 %), a 5 s window holding 39.7 periods, not a
    # whole number (< 0.3 %), and at 200 Hz the bilinear filter's 0.2 % at 8 Hz.
    a = 0.5
    x = _tone(a, F_TONE_HZ, fs, 30.0)
    cc = criteria.continuous_comfort(x, fs)
    steady = cc[int(15 * fs):]  # the 0.4 Hz high-pass has settled
    assert steady.size > 0
    np.testing.assert_allclose(steady, a / math.sqrt(2) * WB_AT_TONE, rtol=rel)


def test_continuous_comfort_window_count_and_equivalence_to_weighted_rms():
    fs = 200.0
    x = np.random.default_rng(0).normal(size=(2, int(5 * fs)))  # exactly one 5 s window
    cc = criteria.continuous_comfort(x, fs)
    assert cc.shape == (2, 1)
    np.testing.assert_allclose(cc[:, 0], criteria.weighted_rms(x, fs, kind="wb"), rtol=1e-10)
    assert criteria.continuous_comfort(x[:, :-1], fs).shape == (2, 0)  # shorter than 5 s: none
    assert criteria.continuous_comfort(np.zeros(1200), fs).shape == (201,)  # 6 s: one per sample
    assert criteria.continuous_comfort(np.zeros(3000), fs, step_s=1.0).shape == (11,)  # 15 s, 1 s steps
    # time along another axis
    np.testing.assert_allclose(criteria.continuous_comfort(x.T, fs, axis=0), cc, rtol=1e-12)


def test_continuous_comfort_follows_a_change_of_level():
    # 20 s at 0.2 m/s² then 20 s at 0.6 m/s²: the moving window tracks the level, and its
    # maximum is the loud part's value, which the whole-record RMS understates.
    fs = 200.0
    x = np.concatenate([_tone(0.2, F_TONE_HZ, fs, 20.0), _tone(0.6, F_TONE_HZ, fs, 20.0, t0_s=20.0)])
    cc = criteria.continuous_comfort(x, fs)
    loud = 0.6 / math.sqrt(2) * WB_AT_TONE
    assert cc.max() == pytest.approx(loud, rel=0.01)
    assert cc[int(10 * fs)] == pytest.approx(loud / 3, rel=0.01)
    assert criteria.weighted_rms(x, fs, kind="wb") < 0.85 * cc.max()


def test_continuous_comfort_rejects_bad_windows():
    with pytest.raises(ValueError, match="window_s"):
        criteria.continuous_comfort(np.zeros(100), 200.0, window_s=0.0)
    with pytest.raises(ValueError, match="step_s"):
        criteria.continuous_comfort(np.zeros(100), 200.0, window_s=0.1, step_s=0.001)


# --- the evaluator: Wb, C_Cz and cost -----------------------------------------


class FakeVecEnv:
    """A native-vector-env stand-in: tone body accelerations, optional ``info["cost"]``."""

    def __init__(self, n, steps, fs=200.0, amplitude=0.3, cost=None, terminate_at=None):
        self.n, self.T, self.fs = n, steps, fs
        self.amplitude, self.cost_fn, self.terminate_at = amplitude, cost, terminate_at
        self.t = 0
        self.unwrapped = self
        self.max_episode_steps = steps
        self.control_dt_s = 1.0 / fs

    def _info(self):
        time = self.t / self.fs
        acc = self.amplitude * np.sin(2 * np.pi * F_TONE_HZ * time) * np.ones((self.n, 2))
        info = {k: np.zeros((self.n, 2)) for k in evaluation._RECORD_KEYS}
        info["body_acc_m_s2"] = acc
        info["air_gap_m"] = np.full((self.n, 2), 0.02)
        info["pitch_rad"] = np.zeros(self.n)
        info["termination"] = np.array(["contact"] * self.n, dtype=object)
        if self.cost_fn is not None:
            info["cost"] = self.cost_fn(self.t)
        return info

    def reset(self, seed=None):
        self.t = 0
        return np.zeros((self.n, 3), np.float32), self._info()

    def step(self, action):
        self.t += 1
        term = np.zeros(self.n, bool)
        if self.terminate_at is not None and self.t >= self.terminate_at:
            term[:] = True
        trunc = np.full(self.n, self.t >= self.T)
        return np.zeros((self.n, 3), np.float32), np.zeros(self.n), term, trunc, self._info()


class Zero:
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros((np.atleast_2d(obs).shape[0], 4), np.float32), state


def _metrics(env, n=2):
    recs = evaluation._rollout_vec(Zero(), env, "fake", list(range(n)), "zero", True)
    return recs, [evaluation.episode_metrics(r) for r in recs]


def test_env_without_cost_reports_nan_not_zero():
    recs, ms = _metrics(FakeVecEnv(2, 1000))
    assert all(r.cost is None for r in recs)
    for m in ms:
        assert math.isnan(m.total_cost) and math.isnan(m.cost_violation_steps)
    s = evaluation.summarize(ms)["zero"]["fake"]
    assert math.isnan(s["total_cost"]["mean"]) and math.isnan(s["cost_violation_steps"]["mean"])


def test_vector_cost_is_summed_and_violations_counted():
    # pod 0: cost 0.5 every 10th step; pod 1: never
    def cost(t):
        return np.array([0.5 if t % 10 == 0 else 0.0, 0.0])

    recs, ms = _metrics(FakeVecEnv(2, 1000, cost=cost))
    assert recs[0].cost.shape == (1000,)
    assert ms[0].total_cost == pytest.approx(50.0) and ms[0].cost_violation_steps == 100
    assert ms[1].total_cost == 0.0 and ms[1].cost_violation_steps == 0


def test_scalar_cost_is_broadcast_to_every_pod():
    _, ms = _metrics(FakeVecEnv(3, 100, cost=lambda t: 1.0), n=3)
    assert [m.total_cost for m in ms] == [100.0] * 3 and [m.cost_violation_steps for m in ms] == [100] * 3


def test_cost_stops_at_the_episode_end():
    _, ms = _metrics(FakeVecEnv(2, 1000, cost=lambda t: np.ones(2), terminate_at=400))
    assert ms[0].termination == "contact" and ms[0].total_cost == 400.0


def test_wb_and_continuous_comfort_in_the_metrics():
    recs, ms = _metrics(FakeVecEnv(2, 1000))  # 5 s at 200 Hz: one window
    m = ms[0]
    assert m.wb_rms_m_s2 > 0 and m.wk_rms_m_s2 > 0
    # one 5 s window: C_Cz max is the Wb RMS of the episode
    assert m.en12299_ccz_m_s2 == pytest.approx(m.wb_rms_m_s2, rel=1e-10)
    acc = recs[0].signals["body_acc_m_s2"]
    assert m.wb_rms_m_s2 == pytest.approx(float(np.sqrt(np.mean(criteria.weighted_rms(acc.T, 200.0, "wb") ** 2))))
    # a shorter episode has no whole window
    _, short = _metrics(FakeVecEnv(2, 999))
    assert math.isnan(short[0].en12299_ccz_m_s2) and short[0].wb_rms_m_s2 > 0
    # a longer one has a series; the maximum is at least its whole-episode mean level
    _, long = _metrics(FakeVecEnv(2, 2000))
    assert long[0].en12299_ccz_m_s2 >= 0.99 * long[0].wb_rms_m_s2


def test_new_fields_reach_rows_summaries_and_the_report(tmp_path):
    _, a = _metrics(FakeVecEnv(2, 1000, cost=lambda t: np.array([1.0, 0.0])))
    _, b = _metrics(FakeVecEnv(2, 1000, amplitude=0.6))
    for m in b:
        m.controller = "loud"
    ms = a + b
    row = ms[0].row()
    for k in ("wk_rms_m_s2", "wb_rms_m_s2", "en12299_ccz_m_s2", "total_cost", "cost_violation_steps"):
        assert k in row and k in evaluation.NUMERIC_METRICS
    s = evaluation.summarize(ms, reference="zero")
    assert s["zero"]["fake"]["total_cost"]["mean"] == pytest.approx(500.0)
    assert s["loud"]["fake"]["vs_zero"]["wb_rms_m_s2"]["relative_difference"] == pytest.approx(1.0, rel=1e-6)
    meta = {"env_id": "fake", "controllers": ["zero", "loud"], "scenarios": ["fake"], "seeds": [0, 1],
            "env_kwargs": {}}
    path = tmp_path / "report.md"
    report.write_markdown(path, s, meta, {}, "zero")
    text = path.read_text()
    assert "Wb RMS [m/s²]" in text and "C_Cz max [m/s²]" in text and "total cost" in text
    assert "Δ Wb vs zero" in text and "+100.0 %" in text
    loud_row = next(line for line in text.splitlines() if line.startswith("| loud |"))
    assert "n/a" in loud_row  # no cost signal for "loud": shown as n/a, not 0
    # JSON: NaN becomes null (hyperloop_env.utils.io.jsonable), never 0
    from hyperloop_env.utils.io import jsonable

    assert json.loads(json.dumps(jsonable(b[0].row())))["total_cost"] is None
