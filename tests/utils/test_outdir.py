"""Output directories: nothing deleted that was not written, a lock, checks before work."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from hyperloop_env.utils.outdir import (LOCK_NAME, MANIFEST_NAME, STAGING_MARKER, STAGING_PREFIX, OutputDir,
                                        OutputDirError, check_output_file, is_staging_dir, write_output_file)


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


def test_second_run_is_refused_without_overwrite(tmp_path):
    out = tmp_path / "o"
    with OutputDir(out, "benchmark") as od:
        od.stage(lambda d: _write(d, {"report.md": "v1"}))
    before = _snapshot(out)
    with pytest.raises(OutputDirError, match=r"already holds the outputs of an earlier benchmark run \(1 files: "
                                             r"report.md\): use --overwrite to replace that run, or a new --out"):
        with OutputDir(out, "benchmark") as od:
            od.stage(lambda d: _write(d, {"report.md": "v2"}))
    assert _snapshot(out) == before


def test_overwrite_leaves_exactly_the_new_runs_files_and_the_users(tmp_path):
    out = tmp_path / "o"
    with OutputDir(out, "benchmark") as od:
        od.stage(lambda d: _write(d, {"report.md": "v1", "figures/a.png": "a", "figures/old/b.png": "b"}))
    (out / "mine.txt").write_text("user file")
    (out / "figures" / "my_plot.png").write_text("user figure")
    with OutputDir(out, "benchmark", overwrite=True) as od:
        od.stage(lambda d: _write(d, {"report.md": "v2", "figures/c.png": "c"}))
        # until the run succeeds, the manifest still lists the old files (a crash leaves nothing unlisted)
        assert {"figures/a.png", "figures/c.png"} <= set(json.loads((out / MANIFEST_NAME).read_text())["files"])
    assert (out / "report.md").read_text() == "v2"
    assert json.loads((out / MANIFEST_NAME).read_text())["files"] == ["figures/c.png", "report.md"]
    assert not (out / "figures" / "a.png").exists() and not (out / "figures" / "old").exists()
    assert (out / "mine.txt").read_text() == "user file"
    assert (out / "figures" / "my_plot.png").read_text() == "user figure"
    # a new output landing on the user's file is refused, even with overwrite, and nothing moves
    with pytest.raises(OutputDirError, match="mine.txt"):
        with OutputDir(out, "benchmark", overwrite=True) as od:
            od.stage(lambda d: _write(d, {"report.md": "v3", "mine.txt": "clobber"}))
    assert (out / "report.md").read_text() == "v2"
    assert (out / "mine.txt").read_text() == "user file"
    # a failed overwrite removes nothing of the old run
    with pytest.raises(RuntimeError):
        with OutputDir(out, "benchmark", overwrite=True) as od:
            raise RuntimeError("evaluation failed")
    assert (out / "figures" / "c.png").read_text() == "c"


def test_resume_continues_its_own_directory_and_removes_nothing(tmp_path):
    run = tmp_path / "run"
    with OutputDir(run, "train") as od:
        od.stage(lambda d: _write(d, {"model.zip": "w1", "checkpoints/c1.zip": "c1"}))
    with OutputDir(run, "train", resume=True) as od:
        od.stage(lambda d: _write(d, {"model.zip": "w2", "checkpoints/c2.zip": "c2"}))
    assert (run / "model.zip").read_text() == "w2" and (run / "checkpoints" / "c1.zip").read_text() == "c1"
    assert json.loads((run / MANIFEST_NAME).read_text())["files"] == ["checkpoints/c1.zip", "checkpoints/c2.zip",
                                                                    "model.zip"]
    with pytest.raises(OutputDirError, match="outputs of 'train'"):  # resume is for the tool's own directory
        OutputDir(run, "sweep", resume=True).check()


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
        with OutputDir(out, "benchmark", overwrite=True) as od:
            od.stage(boom)
    assert (out / "report.md").read_text() == "old"
    assert not any(p.name.startswith(STAGING_PREFIX) for p in out.iterdir())


def test_stale_staging_of_a_killed_writer_is_cleaned(tmp_path):
    out = tmp_path / "o"
    with OutputDir(out, "benchmark") as od:
        od.stage(lambda d: _write(d, {"report.md": "r"}))
    stale = out / f"{STAGING_PREFIX}999-deadbeef"
    _write(stale, {"metrics.json": "partial", STAGING_MARKER: "{}"})
    with OutputDir(out, "benchmark", overwrite=True):
        pass
    assert not stale.exists()
    assert (out / "report.md").read_text() == "r"


@pytest.mark.parametrize("name, marker", [(f"{STAGING_PREFIX}backup", True), (f"{STAGING_PREFIX}999-deadbeef", False),
                                          (f"{STAGING_PREFIX}backup", False)])
def test_a_users_folder_named_like_staging_is_never_removed(tmp_path, name, marker):
    out = tmp_path / "o"
    mine = out / name
    _write(mine, {"precious.txt": "mine", **({STAGING_MARKER: "{}"} if marker else {})})
    before = _snapshot(out)
    for ow in (False, True):
        with pytest.raises(OutputDirError, match="not empty"):
            with OutputDir(out, "benchmark", overwrite=ow):
                pass
    assert _snapshot(out) == before
    assert not is_staging_dir(mine)


def test_single_output_file_checks(tmp_path):
    f = tmp_path / "r.json"
    f.write_text("keep")
    with pytest.raises(OutputDirError, match="exists: pass --overwrite"):
        check_output_file(f)
    assert check_output_file(f, overwrite=True) == f
    with pytest.raises(OutputDirError, match="is a directory"):
        check_output_file(tmp_path, overwrite=True)
    with pytest.raises(OutputDirError, match="is a file"):
        check_output_file(f / "x.json")
    write_output_file(tmp_path / "new" / "a.json", "{}")
    assert (tmp_path / "new" / "a.json").read_text() == "{}"
    assert sorted(p.name for p in (tmp_path / "new").iterdir()) == ["a.json"]
    assert f.read_text() == "keep"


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
