"""Keep numba's on-disk cache of the compiled kernels consistent with their sources.

numba invalidates a cached function only when the file that defines it changes, not
when a function it calls (in another file) does: after an edit of ``physics.py`` the
cached task step of ``tasks.py`` would go on running the old physics. The kernels
live in three files (``model/track.py`` <- ``model/physics.py`` <- ``envs/tasks.py``) and
compile in the parameter-row indices of ``model/kernel_row.py`` as constants, so this
module keeps a digest of the four next to numba's cache and drops the kernels' cache
entries (in each source's ``__pycache__``) when it changes. It runs once, on import of :mod:`hyperloop_env.model.track`, before any kernel
is called. With ``NUMBA_CACHE_DIR`` set, numba keeps its cache elsewhere and this
check does nothing (clear that directory after editing the kernels).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

#: the kernels' sources, relative to the ``hyperloop_env`` package directory
KERNEL_SOURCES = ("model/track.py", "model/kernel_row.py", "model/physics.py", "envs/tasks.py")
_STAMP = "hyperloop_kernels.sha256"


def sources_digest(package_dir: Path) -> str:
    h = hashlib.sha256()
    for name in KERNEL_SOURCES:
        h.update((package_dir / name).read_bytes())
    return h.hexdigest()


def check(package_dir: Path | None = None) -> bool:
    """Drop stale kernel cache entries; returns True if it dropped any."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return False
    package_dir = package_dir or Path(__file__).resolve().parents[1]
    cache = package_dir / "model" / "__pycache__"
    try:
        digest = sources_digest(package_dir)
        stamp = cache / _STAMP
        if stamp.is_file() and stamp.read_text().strip() == digest:
            return False
        dropped = False
        for name in KERNEL_SOURCES:
            source = package_dir / name
            source_cache = source.parent / "__pycache__"
            if not source_cache.is_dir():
                continue
            for f in source_cache.iterdir():
                if f.suffix in (".nbi", ".nbc") and f.name.startswith(source.stem + "."):
                    f.unlink(missing_ok=True)
                    dropped = True
        cache.mkdir(exist_ok=True)
        tmp = cache / f"{_STAMP}.{os.getpid()}"
        tmp.write_text(digest)
        os.replace(tmp, stamp)  # atomic: concurrent imports (Ray workers) see one stamp or the other
        return dropped
    except OSError:  # a read-only install: numba then caches in its user-wide directory
        return False
