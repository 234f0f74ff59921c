"""Property-based tests (hypothesis): any config value or train.py flag is accepted or refused by name.

Values are drawn from the declared configuration (:data:`agents.checks.CHECKS`, its ceilings
:data:`agents.checks.CEILINGS` and boolean keys :data:`agents.checks.BOOL_KEYS`): plausible ones,
the boundaries of every ceiling, and hostile ones (booleans, NaN, infinities, huge and tiny numbers,
numeric and non-numeric strings, wrong types, code in literal strings). Each config is either
accepted by :func:`agents.config.validate_hyperparams` (nothing is trained), with no boolean read as
a number, nothing above its ceiling and nothing non-finite, or refused with a one-line
``ValueError`` that starts with the file and the key. Each command line is either accepted by
train.py's parser and :func:`agents.train.prepare.resolve_new_run` or refused with exit status 2 or
a :class:`agents.train.common.CLIError` naming the flag: never another exception.
"""

from __future__ import annotations

import contextlib
import io
import math

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from agents import config as cfg  # noqa: E402
from agents.checks import BOOL_KEYS, CEILINGS, CHECKS, MAX_EVAL_SEEDS  # noqa: E402

_FUZZ = settings(max_examples=400, derandomize=True, deadline=None, database=None,
                 suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# the boundaries of every ceiling, as numbers and as YAML-style strings
_BOUNDARIES = sorted({x for c in CEILINGS.values() for x in (c - 1, c, c + 1)})
_NUMBER = st.one_of(
    st.integers(-3, 3),
    st.integers(-(2**70), 2**70),
    st.sampled_from(_BOUNDARIES),
    st.sampled_from([b + 0.0 for b in _BOUNDARIES] + [2.5, 1e-300, 5e-324, -0.0, 1e308, 0.99, 1.0, 1e-4]),
    st.floats(allow_nan=True, allow_infinity=True),
)
_TEXT = st.one_of(
    st.sampled_from(["3e-4", "1e5", "1e400", "nan", "inf", "-inf", "-1", "0", "lin_3e-4", "lin_-1", "lin_nan",
                     "auto", "auto_0.1", "auto_-1", "fast", "", "true", "step", "episode", "normal",
                     "ornstein-uhlenbeck", "MlpPolicy", "suite:standard", "suite:nope", "lead_pd", "standard",
                     "roughness"]),
    _NUMBER.map(str),
    st.text(max_size=6),
)
# zoo-style literal strings: the shipped ones, near misses and code that must never run
_MARK = "/tmp/hyperloop_fuzz_marker_must_not_exist"
_LITERALS = st.sampled_from([
    "dict(net_arch=[64, 64])", "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-2.0)",
    "dict(net_arch=[128, 128])", "dict(activation_fn=nn.Tanh, net_arch=[8])", "dict(net_arch=[5000])",
    "dict(net_arch=[True])", "dict(log_std_init=nan)", "dict(n_critics=10**9)", "dict(net_arch=[64] * 1000)",
    "{'norm_obs': True, 'norm_reward': True}", "{'norm_obs': 1}", "{'clip_obs': True}", "{'gamma': nan}",
    f"dict(x=torch.os.system('touch {_MARK}'))", f"__import__('os').system('touch {_MARK}')",
    f"open('{_MARK}', 'w')", "dict(**{'a': 1})", "nn.Module.__subclasses__()", "(lambda: 1)()",
    "[x for x in range(10**9)]", "dict(net_arch=[64, 64]", "th.nn.ReLU", "torch.optim.Adam", "nn.ReLU.mro",
])
_SCALAR = st.one_of(st.booleans(), st.none(), _NUMBER, _TEXT)
_VALUE = st.one_of(
    _SCALAR, _SCALAR, _SCALAR, _LITERALS,
    st.lists(_SCALAR, max_size=4),
    st.lists(st.one_of(st.integers(0, 2**33), st.booleans()), max_size=4),
    st.sampled_from([[1, "step"], [True, "step"], [1, "episode"], [2**40, "step"], ["roughness"], ["nope"],
                     [1_000_000, 1_000_001], list(range(MAX_EVAL_SEEDS + 1)), {"episode_s": 0.5},
                     {"max_episode_steps": True}, {"max_episode_steps": 10**8}, {"max_episode_steps": 100},
                     {"norm_obs": True}, [{"scenario": "roughness"}], {}]),
    st.dictionaries(st.sampled_from(["norm_obs", "clip_obs", "gamma", "episode_s", "max_episode_steps", "x"]),
                    _SCALAR, max_size=2),
)
_EXTRA_KEYS = ["policy_kwargs", "normalize", "bogus_key"]


def _bools_in(v) -> bool:
    if isinstance(v, bool):
        return True
    return isinstance(v, (list, tuple)) and any(_bools_in(x) for x in v)


def _for_key(key):
    """Values aimed at ``key``'s declaration (its ceiling's boundary, booleans, zero and one), or any value."""
    if key in CEILINGS:
        c = CEILINGS[key]
        aimed = st.sampled_from([c - 1, c, c + 1, float(c + 1), str(c + 1), f"{c + 1:e}", 10**30, True, False])
    elif key in BOOL_KEYS:
        aimed = st.sampled_from([True, False, 0, 1, "true", None])
    else:
        aimed = st.sampled_from([True, False, 0, 1, -1, float("nan"), float("inf"), "1e5", None])
    return st.one_of(aimed, _VALUE)


def _config(algo):
    keys = sorted((set(CHECKS) | set(_EXTRA_KEYS)) & (cfg.accepted_keys(algo) | {"bogus_key"}))
    return st.lists(st.sampled_from(keys), min_size=1, max_size=4, unique=True).flatmap(
        lambda ks: st.fixed_dictionaries({k: _for_key(k) for k in ks}))


def _one_key(algo):
    keys = sorted((set(CHECKS) | set(_EXTRA_KEYS)) & cfg.accepted_keys(algo))
    return st.sampled_from(keys).flatmap(lambda k: st.fixed_dictionaries({k: _for_key(k)}))


_ALGO_AND_CONFIG = st.sampled_from(cfg.ALGOS).flatmap(lambda a: st.tuples(st.just(a), _config(a)))
_ALGO_AND_ONE_KEY = st.sampled_from(cfg.ALGOS).flatmap(lambda a: st.tuples(st.just(a), _one_key(a)))


@_FUZZ
@given(_ALGO_AND_ONE_KEY)
def test_one_config_value_is_accepted_within_its_declaration_or_refused_by_key(algo_config):
    _accepted_within_declaration_or_refused_by_key(*algo_config)


@_FUZZ
@given(_ALGO_AND_CONFIG)
def test_a_config_is_accepted_within_its_declaration_or_refused_by_key(algo_config):
    _accepted_within_declaration_or_refused_by_key(*algo_config)


def _accepted_within_declaration_or_refused_by_key(algo, config):
    try:
        hp = cfg.validate_hyperparams(algo, config, "fuzz.yml")
    except ValueError as e:
        msg = str(e)
        assert msg.startswith("fuzz.yml: "), msg
        rest = msg[len("fuzz.yml: "):]
        named = [k for k in config if rest.startswith(k) or (rest.startswith("unknown") and repr(k) in rest)]
        assert named, (config, msg)  # the key comes first
        assert "\n" not in msg and len(msg) < 3000, msg
        assert "Traceback" not in msg
        return
    finally:
        assert not __import__("os").path.exists(_MARK), "a config string ran code"
    for key, value in config.items():
        if key not in BOOL_KEYS and key not in ("normalize", "env_kwargs", "replay_buffer_kwargs",
                                                "rollout_buffer_kwargs", "policy_kwargs"):
            assert not _bools_in(value), f"{key}: {value!r} accepted (a boolean read as a number)"
        got = hp[key]
        if key in CEILINGS:
            n = len(got) if isinstance(got, list) else got
            assert n <= CEILINGS[key], f"{key}: {value!r} accepted above the ceiling {CEILINGS[key]}"
        if isinstance(got, float):
            assert math.isfinite(got), f"{key}: {value!r} accepted as {got!r}"
        if key in CHECKS and isinstance(value, str) and key not in ("policy", "residual_base", "benchmark_suite",
                                                                     "conditions", "noise_type", "ent_coef",
                                                                     "target_entropy", "learning_rate", "clip_range",
                                                                     "clip_range_vf"):
            assert not isinstance(got, str), f"{key}: the string {value!r} was not read as a number"
    if "policy_kwargs" in config:
        cfg.algo_kwargs(algo, hp, n_actions=4)  # the accepted string is read again the same way


# --------------------------------------------------------------------------- train.py's flags

_FLAG_TEXT = st.one_of(
    _TEXT, st.integers(-10, 10**12).map(str),
    st.sampled_from(["1e400", "2.5e0", "1.5", "9" * 5000, "0-4294967296", "1000000", "999999", "10001",
                     "1,2,-3", "3,4", "0-3", "5-1", "1-", "cpu", "cuda", "cuda:7", "mps", "auto", "meta", "xla",
                     "{\"episode_s\": NaN}", "{\"episode_s\": 1e999}", "{\"episode_s\": \"x\"}", "[1]", "{",
                     "[" * 100_000, "{\"max_episode_steps\": true}", "../x", ".hidden", "x" * 300, "ok_name"]),
)
_FLAGS = ["--timesteps", "--n-envs", "--seed", "--threads", "--eval-seeds", "--scenarios", "--device",
          "--env-kwargs", "--verbose", "--name", "--algo"]


@_FUZZ
@given(st.dictionaries(st.sampled_from(_FLAGS), _FLAG_TEXT, min_size=1, max_size=3),
       st.sampled_from(["sac", "td3"]))
def test_a_flag_value_is_accepted_or_refused_by_flag(flags, algo):
    from agents.train.cli import build_parser, check_device
    from agents.train.common import CLIError
    from agents.train.prepare import resolve_new_run

    argv = ["--algo", algo, "--no-progress"] + [f"{k}={v}" for k, v in flags.items()]
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            args = build_parser().parse_args(argv)
    except SystemExit as e:
        assert e.code == 2, (argv, e.code)
        last = err.getvalue().strip().splitlines()[-1]
        assert last.startswith("train.py: error: "), last
        assert any(k in last for k in flags), (flags, last)  # names the flag
        return
    try:
        check_device(args.device)
        resolve_new_run(args)
    except CLIError as e:
        msg = str(e)
        assert "\n" not in msg and len(msg) < 3000, msg
        assert any(k in msg for k in flags), (flags, msg)  # names the flag it came from
