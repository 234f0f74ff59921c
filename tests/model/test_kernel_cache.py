"""The numba cache of the kernels follows edits of any of the kernel files."""

import shutil
from pathlib import Path

from hyperloop_env.model import kernel_cache

PKG = Path(kernel_cache.__file__).resolve().parents[1]  # the hyperloop_env package directory


def _copy_package(tmp_path):
    d = tmp_path / "pkg"
    for name in kernel_cache.KERNEL_SOURCES:
        (d / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(PKG / name, d / name)
        (d / name).parent.joinpath("__pycache__").mkdir(exist_ok=True)
    return d


def test_stale_entries_are_dropped_when_a_kernel_source_changes(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    d = _copy_package(tmp_path)
    kernel_cache.check(d)  # first run: writes the stamp
    entries = [d / "envs" / "__pycache__" / "tasks._make_task_steps.locals.pod_task_step-300.py311.nbi",
               d / "model" / "__pycache__" / "physics._pod_rhs-1.py311.1.nbc"]
    other = d / "model" / "__pycache__" / "criteria.foo-1.py311.nbi"
    for f in entries + [other]:
        f.write_bytes(b"x")
    assert kernel_cache.check(d) is False  # unchanged sources: the cache stays
    assert all(f.exists() for f in entries)
    physics = d / "model" / "physics.py"
    physics.write_text(physics.read_text() + "\n# edited\n")
    assert kernel_cache.check(d) is True
    assert not any(f.exists() for f in entries)
    assert other.exists()  # other modules' entries are left alone
    assert kernel_cache.check(d) is False


def test_numba_cache_dir_disables_the_check(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert kernel_cache.check(_copy_package(tmp_path)) is False
