"""Output directories that lose nothing: a manifest of what was written, a lock, checks before work.

Every command that writes results (benchmark, reproduction, training run, sweep) goes
through :class:`OutputDir`:

* **It writes into a new directory, an empty one, or -- when asked -- one it wrote before.**
  A directory it wrote holds ``.hyperloop_env-manifest.json``, which lists every file it put
  there. A non-empty directory without that manifest, or a path that is a file, is refused
  before any work (:meth:`OutputDir.check`), naming what is there.
* **One directory, one run.** A second run into a directory the same tool already wrote is
  refused unless the caller says what it wants: ``overwrite=True`` (``--overwrite``) makes
  the directory hold exactly the new run's files -- when the new run has succeeded, the
  files the old manifest lists that the new run did not write are removed, and the manifest
  lists only the new run's files; ``resume=True`` (``train.py --resume`` continuing its run,
  a sweep driver re-run resuming its trials) continues the old run in place: its listed files
  may be replaced and nothing is removed. A directory written by another tool (a training
  run's directory given to the benchmark) is refused unless ``overwrite``, which then adds
  this tool's files there and removes nothing of the other tool's.
* **Nothing it did not write is deleted or replaced.** Files the manifest does not list are
  never deleted or renamed; if a new output would land on such a file, that is an error too,
  even with ``--overwrite``.
* **One writer at a time.** :meth:`OutputDir.__enter__` takes an exclusive ``flock`` on
  ``.hyperloop_env.lock`` in the directory; a second writer fails at once with a message
  naming the first (its command, process id, host and start time). The kernel releases
  the lock when its holder dies, so a crash leaves no stale lock.
* **Writable before work.** :meth:`check` creates and removes a probe file (in the
  directory, or in the nearest existing parent for a new one), so an unwritable location
  fails before anything is computed.
* **Whole or not at all.** Outputs are built in a staging directory inside the output
  directory (:meth:`OutputDir.stage`) and moved into place file by file with
  ``os.replace`` when the build succeeded; the manifest is rewritten last. A staging
  directory left by a killed process is recognised by its name (the prefix, a process id and
  a random suffix) *and* the marker file it made inside, and removed by the next writer; a
  folder that merely starts with the prefix is the user's and is never touched. A directory
  this object created is removed again if the work failed and nothing was written to it.
* **Single files** (``python -m hyperloop_env.speed --out FILE``): :func:`check_output_file`
  refuses, before any work, a directory, an unwritable place, or an existing file without
  ``--overwrite``; :func:`write_output_file` writes through a temporary sibling and a rename.

Written by hand: neither the standard library nor our dependencies offer manifest-based
output directories (``tempfile`` and ``shutil`` give the primitives used here).
"""

from __future__ import annotations

import contextlib
import datetime
import json
import os
import re
import shutil
import socket
import sys
import uuid
from pathlib import Path
from typing import Callable, Iterable

__all__ = ["MANIFEST_NAME", "LOCK_NAME", "OutputDirError", "OutputDir", "HELP_TEXT", "is_staging_dir",
           "check_output_file", "write_output_file"]

MANIFEST_NAME = ".hyperloop_env-manifest.json"
LOCK_NAME = ".hyperloop_env.lock"
STAGING_PREFIX = ".hyperloop_env-staging-"
STAGING_MARKER = ".hyperloop_env-staging-marker"
_STAGING_RE = re.compile(re.escape(STAGING_PREFIX) + r"[0-9]+-[0-9a-f]{8}")
_OURS = (MANIFEST_NAME, LOCK_NAME)

#: the sentence every ``--out`` / ``--overwrite`` help text ends with
HELP_TEXT = ("The directory must be new or empty; one this command wrote before (it keeps a manifest of its "
             "files there) is refused unless --overwrite, which makes it hold exactly the new run's files (the "
             "old run's listed files are removed), or unless the command continues its own run there (train.py "
             "--resume, a sweep re-run). Nothing it did not write is ever deleted or renamed. A second writer to "
             "the same directory fails at once.")


def is_staging_dir(path: Path) -> bool:
    """``path`` is a staging directory :meth:`OutputDir.stage` made: its name pattern and its marker file.

    A folder whose name merely starts with the prefix (a user's) is not one.
    """
    path = Path(path)
    return (bool(_STAGING_RE.fullmatch(path.name)) and path.is_dir() and not path.is_symlink()
            and (path / STAGING_MARKER).is_file())


class OutputDirError(ValueError):
    """The output location cannot be used as asked; the message says why and what to do."""


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def read_manifest(path: Path) -> dict | None:
    """The manifest of directory ``path``, or None if it has none (or it is unreadable)."""
    try:
        data = json.loads((Path(path) / MANIFEST_NAME).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or not isinstance(data.get("files"), list):
        return None
    return data


class OutputDir:
    """A directory a command writes its outputs into; see the module docstring for the rules.

    Parameters
    ----------
    path
        The output directory.
    tool
        Who writes (``"benchmark"``, ``"reproduce"``, ``"train"``, ``"sweep"``): a directory
        whose manifest names another tool is refused unless ``overwrite``.
    overwrite
        A directory this tool wrote before: the new run replaces the old one (when it has
        succeeded, the old manifest's files it did not write are removed). Another tool's
        directory: add this tool's files there, removing nothing. Never touches unlisted files.
    resume
        A directory this tool wrote before: continue that run in place (its listed files may
        be replaced, nothing is removed). For ``train.py --resume`` and a sweep re-run.
        Without ``overwrite`` or ``resume``, a directory this tool already wrote files to is
        refused before any work.
    command
        What to show a second writer (default: this process's command line).
    """

    def __init__(self, path, tool: str, overwrite: bool = False, command: str | None = None, *,
                 resume: bool = False):
        self.path = Path(path)
        self.tool = str(tool)
        self.overwrite = bool(overwrite)
        self.resume = bool(resume)
        self._previous: set[str] | None = None  # the old run's files, removed at a successful exit (overwrite)
        self._fresh: set[str] = set()  # the files this object recorded
        self.command = command if command is not None else " ".join([Path(sys.argv[0]).name] + sys.argv[1:])
        self._lock_fd = None
        self._created: list[Path] = []  # directories this object created (removed again if nothing was written)
        self._wrote = False
        self.manifest: dict | None = None

    # ------------------------------------------------------------------ checks (no side effects)
    def check(self) -> "OutputDir":
        """Raise :class:`OutputDirError` if the directory cannot be used; changes nothing."""
        p = self.path
        if p.exists() and not p.is_dir():
            raise OutputDirError(f"output {p} is an existing file, not a directory: choose another --out "
                                 "(nothing was written)")
        if p.is_dir():
            entries = sorted(e.name for e in p.iterdir() if e.name not in _OURS and not is_staging_dir(e))
            manifest = read_manifest(p)
            if entries and manifest is None:
                shown = ", ".join(entries[:5]) + (", ..." if len(entries) > 5 else "")
                raise OutputDirError(f"output directory {p} is not empty ({shown}) and was not written by "
                                     f"hyperloop_env: choose a new or empty --out (nothing was written or deleted)")
            if manifest is not None and manifest.get("tool") != self.tool and not self.overwrite:
                raise OutputDirError(f"output directory {p} holds the outputs of '{manifest.get('tool')}', not of "
                                     f"'{self.tool}': choose another --out, or pass --overwrite to add this "
                                     f"{self.tool}'s files there (only files its manifest lists can be replaced)")
            listed = manifest.get("files") if manifest is not None else None
            if (manifest is not None and manifest.get("tool") == self.tool and listed and not self.overwrite
                    and not self.resume):
                shown = ", ".join(map(str, listed[:3])) + (", ..." if len(listed) > 3 else "")
                raise OutputDirError(f"output directory {p} already holds the outputs of an earlier {self.tool} run "
                                     f"({len(listed)} files: {shown}): use --overwrite to replace that run, or a new "
                                     "--out (nothing was written)")
            self._check_writable(p)
        else:
            parent = p.parent
            while not parent.exists():
                parent = parent.parent
            if not parent.is_dir():
                raise OutputDirError(f"cannot create output directory {p}: {parent} is a file")
            self._check_writable(parent)
        return self

    @staticmethod
    def _check_writable(d: Path) -> None:
        probe = d / f".hyperloop_env-probe-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        try:
            probe.write_bytes(b"")
            probe.unlink()
        except OSError as e:
            raise OutputDirError(f"output location {d} is not writable ({e.strerror or e}): choose another --out "
                                 "(checked before any work; nothing was computed)") from None

    # ------------------------------------------------------------------ lock
    def __enter__(self) -> "OutputDir":
        self.check()
        p = self.path
        missing = []
        q = p
        while not q.exists():
            missing.append(q)
            q = q.parent
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise OutputDirError(f"cannot create output directory {p}: {e.strerror or e}") from None
        self._created = list(reversed(missing))
        self._take_lock()
        try:
            self.manifest = read_manifest(p)
            if (self.overwrite and not self.resume and self.manifest is not None
                    and self.manifest.get("tool") == self.tool):
                self._previous = set(self.manifest["files"])  # this tool's earlier run: replaced by this one
            self._remove_stale_staging()
        except BaseException:
            self._release()
            raise
        return self

    def _take_lock(self) -> None:
        import fcntl

        lock = self.path / LOCK_NAME
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = json.loads(os.pread(fd, 4096, 0).decode() or "{}")
            except ValueError:
                holder = {}
            os.close(fd)
            who = (f"'{holder.get('command', '?')}' (pid {holder.get('pid', '?')} on {holder.get('host', '?')}, "
                   f"since {holder.get('started', '?')})") if holder else "another process"
            raise OutputDirError(f"output directory {self.path} is being written by {who}: wait for it to finish "
                                 "or choose another --out") from None
        info = json.dumps({"command": self.command, "pid": os.getpid(), "host": socket.gethostname(),
                           "started": _now(), "tool": self.tool}).encode()
        os.ftruncate(fd, 0)
        os.pwrite(fd, info, 0)
        self._lock_fd = fd

    def _release(self) -> None:
        if self._lock_fd is not None:
            with contextlib.suppress(OSError):
                os.ftruncate(self._lock_fd, 0)
            os.close(self._lock_fd)  # closing releases the flock
            self._lock_fd = None

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc_type is None and self._wrote and self._previous is not None and self._lock_fd is not None:
            self._drop_previous()
        self._release()
        if not self._wrote and self._created:
            # created for this command and nothing landed: leave no empty directory behind
            with contextlib.suppress(OSError):
                (self.path / LOCK_NAME).unlink()
            for d in reversed(self._created):
                with contextlib.suppress(OSError):
                    d.rmdir()  # only removes it if empty
        elif not self._wrote:
            with contextlib.suppress(OSError):
                if (self.path / LOCK_NAME).stat().st_size == 0:
                    (self.path / LOCK_NAME).unlink()
        return False

    def _drop_previous(self) -> None:
        """``overwrite`` of this tool's earlier run, which succeeded: remove the old run's files it did not rewrite."""
        stale = sorted(self._previous - self._fresh)
        self._previous = None
        for rel in stale:
            f = self.path / rel
            with contextlib.suppress(OSError):
                if f.is_file() or f.is_symlink():
                    f.unlink()
            for parent in Path(rel).parents:  # a directory the old run's files left empty
                if str(parent) == ".":
                    break
                with contextlib.suppress(OSError):
                    (self.path / parent).rmdir()  # only if empty
        m = dict(self.manifest or {})
        m.update({"tool": self.tool, "updated": _now(), "files": sorted(self._fresh)})
        self._write_manifest(m)

    # ------------------------------------------------------------------ writing
    def _remove_stale_staging(self) -> None:
        for e in self.path.iterdir():
            if is_staging_dir(e):
                shutil.rmtree(e, ignore_errors=True)  # a staging directory of a killed writer (we hold the lock)

    def listed(self) -> set[str]:
        """Relative paths the current manifest lists."""
        return set(self.manifest["files"]) if self.manifest else set()

    def stage(self, build: Callable[[Path], None]) -> list[str]:
        """Run ``build(staging_dir)``, then move what it wrote into place; returns the relative paths.

        Nothing in the output directory changes if ``build`` raises. A file that would
        replace one the manifest does not list is an error (and nothing is moved).
        """
        if self._lock_fd is None:
            raise RuntimeError("OutputDir.stage() outside 'with OutputDir(...)'")
        staging = self.path / f"{STAGING_PREFIX}{os.getpid()}-{uuid.uuid4().hex[:8]}"
        staging.mkdir()
        marker = staging / STAGING_MARKER
        marker.write_text(json.dumps({"staging_of": "hyperloop_env.utils.outdir", "tool": self.tool,
                                      "pid": os.getpid()}))
        try:
            build(staging)
            files = sorted(str(f.relative_to(staging)) for f in staging.rglob("*")
                           if (f.is_file() or f.is_symlink()) and f != marker)
            self._check_targets(files)
            for rel in files:
                dest = self.path / rel
                dest.parent.mkdir(parents=True, exist_ok=True)
                os.replace(staging / rel, dest)
            self.record(files)
            return files
        finally:
            shutil.rmtree(staging, ignore_errors=True)

    def _check_targets(self, files: Iterable[str]) -> None:
        listed = self.listed()
        clash = []
        for rel in files:
            dest = self.path / rel
            if rel in listed:
                continue
            if dest.exists() or dest.is_symlink():
                clash.append(rel)
            # a file in the way of a directory we need: refuse too
            for parent in Path(rel).parents:
                if str(parent) != "." and (self.path / parent).is_file() and str(parent) not in listed:
                    clash.append(str(parent))
        if clash:
            raise OutputDirError(f"{self.path}: would replace {sorted(set(clash))}, which this directory's manifest "
                                 "does not list (not written by hyperloop_env): move them away or choose another "
                                 "--out (nothing was replaced)")

    def claim(self, rel: str) -> Path:
        """A path inside the directory for a file written in place (checkpoints, logs); recorded in the manifest.

        Refused if something the manifest does not list is already there.
        """
        self._check_targets([rel])
        self.record([rel])
        return self.path / rel

    def record(self, files: Iterable[str]) -> None:
        """Add ``files`` (relative paths) to the manifest and rewrite it atomically."""
        files = set(files)
        self._fresh |= files
        # until a successful exit, the manifest lists the old run's files too: a crash leaves every file listed
        files = sorted(self.listed() | files)
        m = dict(self.manifest or {})
        m.setdefault("created", _now())
        m.update({"tool": m.get("tool", self.tool) if self.manifest else self.tool, "updated": _now(),
                  "files": files})
        self._write_manifest(m)
        self._wrote = True

    def _write_manifest(self, m: dict) -> None:
        tmp = self.path / f"{MANIFEST_NAME}.tmp-{os.getpid()}"
        tmp.write_text(json.dumps(m, indent=1))
        os.replace(tmp, self.path / MANIFEST_NAME)
        self.manifest = m


# ---------------------------------------------------------------------- single output files


def check_output_file(path, overwrite: bool = False, flag: str = "--out") -> Path:
    """Check, before any work, that a command may write the single file ``path``; changes nothing.

    Refused (:class:`OutputDirError`): a directory, an existing file without ``overwrite``
    (it would be replaced), a location that cannot be created or written.
    """
    p = Path(path)
    if p.is_dir():
        raise OutputDirError(f"{flag} {p} is a directory: name a file to write (nothing was computed)")
    if (p.exists() or p.is_symlink()) and not overwrite:
        raise OutputDirError(f"{flag} {p} exists: pass --overwrite to replace it, or choose another {flag} "
                             "(nothing was computed)")
    parent = p.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise OutputDirError(f"cannot create {flag} {p}: {parent} is a file (nothing was computed)")
    if p.parent.exists():
        OutputDir._check_writable(p.absolute().parent)
    else:
        OutputDir._check_writable(parent)
    return p


def write_output_file(path, text: str) -> None:
    """Write ``text`` to ``path`` whole or not at all (a temporary sibling, then ``os.replace``)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}")
    try:
        tmp.write_text(text)
        os.replace(tmp, p)
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()
