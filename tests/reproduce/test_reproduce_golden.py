"""Golden test: every section's paper.json entries, number for number, against a stored copy.

``tests/reproduce/data/paper.json`` is the ``paper.json`` that ``python -m hyperloop_env.reproduce``
wrote before the module was split into the ``hyperloop_env.reproduce`` package. A fresh
:func:`~hyperloop_env.reproduce.build_report` over all of :data:`~hyperloop_env.reproduce.SECTIONS`
must give the same file, key order and float digits included, except for the two
run-dependent entries of ``meta``: the wall-clock ``compute_s`` and the library ``versions``
(masked on both sides; a change of library version that moves a number still fails).

After an intended change of a reproduced number, regenerate the copy with
``python -m hyperloop_env.reproduce --out /tmp/r && cp /tmp/r/paper.json tests/reproduce/data/paper.json``
and review the diff.
"""

import copy
import json
from pathlib import Path

import pytest

from hyperloop_env import reproduce

GOLDEN = Path(__file__).parent / "data" / "paper.json"

#: entries of ``meta`` that change from run to run or install to install, not with the code
RUN_DEPENDENT_META = ("compute_s", "versions")


def _masked(paper: dict) -> dict:
    out = copy.deepcopy(paper)
    for key in RUN_DEPENDENT_META:
        del out["meta"][key]
    return out


def _text(paper: dict) -> str:
    """The file as ``write_report`` writes it (``json.dump(..., indent=2, allow_nan=False)`` and a newline)."""
    return json.dumps(paper, indent=2, allow_nan=False) + "\n"


def _differences(a, b, path="", out=None) -> list:
    """Paths where two JSON trees differ (for a readable failure message)."""
    out = [] if out is None else out
    if isinstance(a, dict) and isinstance(b, dict):
        if list(a) != list(b):
            out.append(f"{path or '/'}: keys {list(a)} != {list(b)}")
        for k in a.keys() & b.keys():
            _differences(a[k], b[k], f"{path}/{k}", out)
    elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b)):
            _differences(x, y, f"{path}[{i}]", out)
    elif a != b or type(a) is not type(b):
        out.append(f"{path}: {a!r} != {b!r}")
    return out


@pytest.fixture(scope="module")
def fresh() -> dict:
    report = reproduce.build_report()  # every section, the default ReproConfig
    assert [s.name for s in report.sections] == [s.name for s in reproduce.SECTIONS]
    return json.loads(_text(report.paper_json()))


@pytest.fixture(scope="module")
def golden() -> dict:
    return json.loads(GOLDEN.read_text(encoding="utf-8"))


def test_run_dependent_keys_are_only_in_meta(fresh, golden):
    assert set(fresh["meta"]) == set(golden["meta"])
    for key in RUN_DEPENDENT_META:
        assert key in fresh["meta"] and key in golden["meta"], key


def test_paper_json_matches_golden(fresh, golden):
    diffs = _differences(_masked(fresh), _masked(golden))
    assert not diffs, "paper.json differs from tests/reproduce/data/paper.json:\n" + "\n".join(diffs[:40])
    # and byte for byte: key order and float digits as write_report writes them
    assert _text(_masked(fresh)) == _text(_masked(golden))


def test_golden_file_is_what_write_report_writes(golden):
    """The stored copy is write_report's format, so the text comparison above is a file comparison."""
    assert GOLDEN.read_text(encoding="utf-8") == _text(golden)
