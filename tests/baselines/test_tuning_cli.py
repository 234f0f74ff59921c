"""``python -m baselines.tuning`` against careless input, and its cache file against a user's file of the same name."""

from __future__ import annotations

import json
import warnings

import pytest

from baselines import tuning
from baselines.tuning import cache


def _cli(argv, capsys):
    try:
        rc = tuning.main(argv)
    except SystemExit as e:
        rc = e.code
    out = capsys.readouterr()
    return rc, out.err


@pytest.fixture
def no_tuning(monkeypatch):
    """Fail if the CLI gets as far as tuning (every check must come before the work)."""
    def boom(*a, **k):
        raise AssertionError("tune_lqr was called")
    monkeypatch.setattr(tuning, "tune_lqr", boom)


@pytest.mark.parametrize("argv, message", [
    (["--seeds", "abc"], "argument --seeds: must be N (the training seeds 0..N-1, N >= 1), A-B or A,B,C, got 'abc'"),
    (["--seeds", "0"], "argument --seeds: must be N"),
    (["--seeds", "1000000"], "--seeds 1000000 is read as a count of seeds (the training seeds 0-999999)"),
    (["--seeds", "5000"], "--seeds 5000: 5,000 seeds is more than the limit of 1,000"),
    (["--seeds", "0-99999999"], "100,000,000 seeds is more than the limit of 1,000"),
    (["--seeds", "1000000-1000002"], "the tuning seeds must be training seeds, in [0, 1,000,000)"),
    (["--budget", "0"], "--budget 0 is outside [1, 100,000]"),
    (["--budget", "x"], "--budget: must be an integer in [1, 100,000], got 'x'"),
    (["--budget", "1000000000"], "--budget 1000000000 is outside [1, 100,000]"),
    (["--env-kwargs", "[1]"], "--env-kwargs must be a JSON object, got '[1]'"),
    (["--env", "nope"], "unknown env id 'nope'; registered: "),
])
def test_bad_flags_are_one_line_errors(argv, message, capsys, no_tuning, tmp_path):
    rc, err = _cli([*argv, "--cache-dir", str(tmp_path / "c")], capsys)
    assert rc == 2 and message in err and "Traceback" not in err
    assert not (tmp_path / "c").exists()


def test_a_users_file_in_the_cache_place_is_refused_before_work(tmp_path, capsys, no_tuning):
    f = tmp_path / cache.CACHE_FILE
    f.write_text('{"my":"data"}\n')
    rc, err = _cli(["--env-kwargs", '{"speed_m_s":123.0}', "--seeds", "1", "--budget", "2", "--cache-dir",
                    str(tmp_path)], capsys)
    assert rc == 2 and f"{f} is not a cache file baselines.tuning wrote" in err and "--overwrite" in err
    assert f.read_text() == '{"my":"data"}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == [cache.CACHE_FILE]


def test_write_entry_never_replaces_a_foreign_file_and_moves_an_unreadable_one_aside(tmp_path):
    f = tmp_path / cache.CACHE_FILE
    f.write_text('{"my":"data"}')
    with pytest.raises(cache.CacheFileError, match="never replaced"):
        cache.write_entry(f, "k", {"options": {}})
    assert f.read_text() == '{"my":"data"}'
    with pytest.warns(UserWarning, match="moved it aside"):
        cache.write_entry(f, "k", {"options": {}}, overwrite=True)
    aside = [p for p in tmp_path.iterdir() if p.name.startswith(f"{cache.CACHE_FILE}.not-a-cache-")]
    assert len(aside) == 1 and aside[0].read_text() == '{"my":"data"}'
    assert json.loads(f.read_text()) == {"format": 1, "entries": {"k": {"options": {}}}}
    # our own cache: entries added, the old ones kept
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cache.write_entry(f, "k2", {"options": {"a": 1}})
    assert set(json.loads(f.read_text())["entries"]) == {"k", "k2"}
    # truncated (unreadable): moved aside with a warning naming the new name, never dropped
    f.write_text('{"format": 1, "entries": {"k": ')
    with pytest.warns(UserWarning, match=r"could not be read .* moved it aside to lqr_tuned\.json\.unreadable-"):
        cache.write_entry(f, "k3", {"options": {}})
    kept = [p for p in tmp_path.iterdir() if p.name.startswith(f"{cache.CACHE_FILE}.unreadable-")]
    assert len(kept) == 1 and kept[0].read_text() == '{"format": 1, "entries": {"k": '
    assert set(json.loads(f.read_text())["entries"]) == {"k3"}


def test_the_automatic_tuning_does_not_replace_a_foreign_file(tmp_path, monkeypatch):
    g = tmp_path / "g"
    g.mkdir()
    (g / cache.CACHE_FILE).write_text('{"my": "data"}')
    with pytest.warns(UserWarning, match="not cached"):
        res = tuning.tune_lqr(tuning.hyperloop_env.QUARTER_ID, {"linear": True, "actuators": "ideal", "speed_m_s": 141.0},
                              seeds=[0], budget=1, cache_dir=g)
    assert res.source == "tuned" and (g / cache.CACHE_FILE).read_text() == '{"my": "data"}'
