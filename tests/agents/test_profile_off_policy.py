"""scripts/profile_off_policy.py (issue 22, point 4): it trains and splits the wall clock, and refuses bad input."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "profile_off_policy.py"


def _run(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], cwd=REPO, capture_output=True, text=True,
                          timeout=300)


@pytest.mark.slow
def test_profile_splits_the_wall_clock():
    r = _run("--steps", 1100, "--rounds", 1, "--variants", "protocol,ratio1")
    assert r.returncode == 0, r.stderr
    rows = [line.split("|")[1:-1] for line in r.stdout.splitlines() if line.startswith("| 1 |")]
    assert [c[1].strip() for c in rows] == ["protocol", "ratio1"]
    assert [int(c[3]) for c in rows] == [2, 16]  # gradient steps per vector step: the config's, then n_envs
    for c in rows:
        shares = [float(x.strip().rstrip("%")) for x in c[7:10]]
        # both timers fired (the rest is what is left, so the sum alone would prove nothing)
        assert float(c[5]) > 0 and shares[0] > 0 and shares[1] > 0 and shares[2] >= 0
        assert abs(sum(shares) - 100) <= 0.5


@pytest.mark.parametrize("args, message", [
    (("--variants", "fast"), "unknown variant(s) ['fast']"),
    (("--steps", 0), "must be an integer >= 1, got '0'"),
    (("--config", "no/such.yml"), "--config: no such file: no/such.yml"),
])
def test_profile_refuses_bad_input(args, message):
    r = _run(*args)
    assert r.returncode == 2 and message in r.stderr, r.stderr
