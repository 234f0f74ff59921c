"""Output directories: nothing deleted that was not written, a lock, checks before work."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from hyperloop_env.utils.outdir import LOCK_NAME, MANIFEST_NAME, STAGING_PREFIX, OutputDir, OutputDirError


def _write(d, files):
    for rel, text in files.items():
        p = d / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)


def _snapshot(d):
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def test_new_directory_gets_files_and_manifest(tmp_path):
    out = tmp_path / "a" / "b"
    with OutputDir(out, "benchmark") as od:
        files = od.stage(lambda d: _write(d, {"report.md": "r", "figures/x.png": "p"}))
    assert files == ["figures/x.png", "report.md"]
    assert (out / "report.md").read_text() == "r"
    m = json.loads((out / MANIFEST_NAME).read_text())
    assert m["tool"] == "benchmark" and m["files"] == ["figures/x.png", "report.md"]
    assert not any(p.name.startswith(STAGING_PREFIX) for p in out.iterdir())


def test_foreign_nonempty_directory_is_refused_and_untouched(tmp_path):
    _write(tmp_path, {"thesis.txt": "my thesis", "sub/notes.txt": "n"})
    before = _snapshot(tmp_path)
    with pytest.raises(OutputDirError, match="not empty.*thesis.txt"):
        OutputDir(tmp_path, "benchmark").check()
    with pytest.raises(OutputDirError, match="not empty"):
        with OutputDir(tmp_path, "benchmark"):
            pass
    assert _snapshot(tmp_path) == before
    assert not (tmp_path / LOCK_NAME).exists()


def test_existing_file_is_refused_even_with_overwrite(tmp_path):
    f = tmp_path / "results"
    f.write_text("keep me")
    for ow in (False, True):
        with pytest.raises(OutputDirError, match="existing file"):
            OutputDir(f, "benchmark", overwrite=ow).check()
    assert f.read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def test_rerun_replaces_only_listed_files(tmp_path):
    out = tmp_path / "o"
    with OutputDir(out, "benchmark") as od:
        od.stage(lambda d: _write(d, {"report.md": "v1"}))
    (out / "mine.txt").write_text("user file")
    with OutputDir(out, "benchmark") as od:  # the same tool: its own directory
        od.stage(lambda d: _write(d, {"report.md": "v2"}))
    assert (out / "report.md").read_text() == "v2"
    assert (out / "mine.txt").read_text() == "user file"
    # a new output landing on the user's file is refused, even with overwrite, and nothing moves
    with pytest.raises(OutputDirError, match="mine.txt"):
        with OutputDir(out, "benchmark", overwrite=True) as od:
            od.stage(lambda d: _write(d, {"report.md": "v3", "mine.txt": "clobber"}))
    assert (out / "report.md").read_text() == "v2"
    assert (out / "mine.txt").read_text() == "user file"


def test_other_tools_directory_needs_overwrite(tmp_path):
    run = tmp_path / "run"
    with OutputDir(run, "train") as od:
        od.stage(lambda d: _write(d, {"model.zip": "weights"}))
    with pytest.raises(OutputDirError, match="outputs of 'train'"):
        OutputDir(run, "benchmark").check()
    with OutputDir(run, "benchmark", overwrite=True) as od:
        od.stage(lambda d: _write(d, {"report.md": "r"}))
    assert (run / "model.zip").read_text() == "weights"
    assert set(json.loads((run / MANIFEST_NAME).read_text())["files"]) == {"model.zip", "report.md"}


def test_failed_build_changes_nothing_and_leaves_no_new_directory(tmp_path):
    out = tmp_path / "new"

    def boom(d):
        (d / "report.md").write_text("half")
        raise RuntimeError("evaluation failed")

    with pytest.raises(RuntimeError):
        with OutputDir(out, "benchmark") as od:
            od.stage(boom)
    assert not out.exists()
    # an existing directory of ours keeps its old report
    with OutputDir(out, "benchmark") as od:
        od.stage(lambda d: _write(d, {"report.md": "old"}))
    with pytest.raises(RuntimeError):
        with OutputDir(out, "benchmark") as od:
            od.stage(boom)
    assert (out / "report.md").read_text() == "old"
    assert not any(p.name.startswith(STAGING_PREFIX) for p in out.iterdir())


def test_stale_staging_of_a_killed_writer_is_cleaned(tmp_path):
    out = tmp_path / "o"
    with OutputDir(out, "benchmark") as od:
        od.stage(lambda d: _write(d, {"report.md": "r"}))
    stale = out / f"{STAGING_PREFIX}999-deadbeef"
    _write(stale, {"metrics.json": "partial"})
    with OutputDir(out, "benchmark"):
        pass
    assert not stale.exists()
    assert (out / "report.md").read_text() == "r"


def test_unwritable_location_fails_before_work(tmp_path):
    if os.geteuid() == 0:
        # root ignores permission bits: a path under a file cannot be created either way
        blocker = tmp_path / "file"
        blocker.write_text("x")
        with pytest.raises(OutputDirError, match="is a file"):
            OutputDir(blocker / "out", "benchmark").check()
        return
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    try:
        with pytest.raises(OutputDirError, match="not writable"):
            OutputDir(d / "out", "benchmark").check()
    finally:
        d.chmod(0o700)


def test_second_writer_fails_fast_naming_the_first(tmp_path):
    out = tmp_path / "o"
    holder = textwrap.dedent(f"""
        import sys, time
        from hyperloop_env.utils.outdir import OutputDir
        with OutputDir({str(out)!r}, "benchmark", command="first-benchmark --out o"):
            print("locked", flush=True)
            sys.stdin.readline()
    """)
    p = subprocess.Popen([sys.executable, "-c", holder], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "locked"
        with pytest.raises(OutputDirError, match=r"being written by 'first-benchmark --out o' \(pid %d" % p.pid):
            with OutputDir(out, "benchmark"):
                pass
    finally:
        p.communicate("\n", timeout=30)
    with OutputDir(out, "benchmark"):  # released when the holder finished
        pass


def test_lock_of_a_killed_writer_does_not_block(tmp_path):
    out = tmp_path / "o"
    holder = f"from hyperloop_env.utils.outdir import OutputDir\nod = OutputDir({str(out)!r}, 'benchmark').__enter__()\n" \
             "import os; os.kill(os.getpid(), 9)"
    subprocess.run([sys.executable, "-c", holder])
    assert (out / LOCK_NAME).exists()
    with OutputDir(out, "benchmark") as od:
        od.stage(lambda d: _write(d, {"report.md": "r"}))
    assert (out / "report.md").exists()
