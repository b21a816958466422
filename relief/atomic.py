"""Atomic file writes (write to a temporary name in the target folder, then rename) and file checksums.

A reader (or a resumed job) therefore sees either the old file, no file, or the complete
new one, never a half-written one, even if the writer is killed.
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
import os
from pathlib import Path

# Temporary files are named ``.<name>.partial-<pid><suffix>``: hidden, and tied to their writer.
PARTIAL_MARK = ".partial-"
# The files completed inside :func:`recording_writes` (per thread and task).
_WRITTEN: contextvars.ContextVar[list | None] = contextvars.ContextVar("photo2relief_written", default=None)


@contextlib.contextmanager
def recording_writes():
    """Yield a list that collects the path of every file an atomic write completes here.

    A job that fails removes exactly these (:func:`remove_written`): what it wrote in this
    run, never a file it did not write, whatever its name.
    """
    written: list[Path] = []
    token = _WRITTEN.set(written)
    try:
        yield written
    finally:
        _WRITTEN.reset(token)


def remove_written(written: list[Path]) -> None:
    """Delete the files of :func:`recording_writes` (so a failed job leaves none of its outputs)."""
    for path in written:
        try:
            path.unlink(missing_ok=True)
        except OSError:
            pass  # a folder that became unwritable: the job's own error says so


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path beside ``path``; on success it is fsynced and renamed onto it.

    On an exception the temporary file is removed and ``path`` is left untouched.
    The temporary name keeps the suffix, so libraries that pick a format from the suffix
    (OpenEXR, Pillow) still work.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}{PARTIAL_MARK}{os.getpid()}{path.suffix}")
    try:
        yield tmp
        with open(tmp, "rb+") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, path)
        record = _WRITTEN.get()
        if record is not None:
            record.append(path)
    finally:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass  # the folder itself is unwritable or gone: the original error says so


def partial_writer_alive(path: str | os.PathLike) -> bool:
    """Whether the process named in a temporary file's ``.partial-<pid>`` still runs here."""
    name = Path(path).name
    pid = name.split(PARTIAL_MARK, 1)[1].split(".")[0] if PARTIAL_MARK in name else ""
    if not pid.isdigit():
        return False
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def sha256_of(path: str | os.PathLike) -> str:
    """The SHA-256 hex digest of a file's bytes, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
