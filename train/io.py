"""Atomic writes and careful reads of the files the project keeps.

Writes go to a temporary file (or staging folder) beside the target and are renamed onto it
when complete, so nothing half-written carries a final name. Reads of a missing, truncated
or foreign file raise :class:`FileProblem` naming the file and what is wrong with it.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

__all__ = [
    "FileProblem",
    "atomic_write",
    "atomic_folder",
    "write_json",
    "read_json",
    "file_sha256",
    "disk_full_message",
]

_DISK_FULL = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)


class FileProblem(ValueError):
    """A file the project reads is missing, truncated or not what it should be."""


def disk_full_message(exc: OSError) -> str | None:
    """A one-line explanation when ``exc`` is a full disk (or a file-size limit), else None."""
    if exc.errno not in _DISK_FULL:
        return None
    where = f" writing {exc.filename}" if exc.filename else ""
    return (
        f"no space left{where} ({os.strerror(exc.errno)}): free some space or write elsewhere; "
        f"nothing incomplete was left under a final name"
    )


def atomic_write(path: str | Path, write: Callable[[str], None], suffix: str = "") -> Path:
    """Call ``write(tmp_path)`` then move ``tmp_path`` onto ``path`` in one rename.

    The temporary file is ``.{name}.tmp-*`` beside ``path`` (a claim of the folder deletes
    any a killed process left). A failed write (a full disk, say) deletes it and leaves what
    was at ``path`` untouched.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.name}.tmp-", suffix=suffix or path.suffix
    )
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; give it the usual mode
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def _default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"cannot serialise {type(obj).__name__}")


def write_json(path: str | Path, data) -> Path:
    """Write ``data`` as indented JSON, atomically."""

    def write(tmp: str) -> None:
        with open(tmp, "w") as fh:
            json.dump(data, fh, indent=2, default=_default)
            fh.write("\n")

    return atomic_write(path, write)


@contextlib.contextmanager
def atomic_folder(path: str | Path, replace: bool = False) -> Iterator[Path]:
    """``with atomic_folder(path) as tmp:`` fill the folder ``tmp``; on success it becomes ``path``.

    ``tmp`` is ``.{name}.staging-*`` beside ``path``; an exception deletes it and leaves ``path``
    as it was. ``path`` must not exist (a folder cannot be renamed over a full one), unless
    ``replace``: then a ``path`` there is moved aside (``.{name}.replaced-*``) once ``tmp`` is
    complete, ``tmp`` takes its name and the old one is deleted.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.staging-"))
    try:
        yield staging
        aside = None
        if replace and path.exists():
            aside = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.replaced-"))
            os.rename(path, aside / path.name)
        os.rename(staging, path)
        if aside is not None:
            shutil.rmtree(aside, ignore_errors=True)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def file_sha256(path: str | Path) -> str:
    """The SHA-256 of a file's bytes (hex): ties a run's files to its ``train.json``."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def read_json(path: str | Path, what: str, keys: tuple[str, ...] = ()) -> dict:
    """Read a JSON object; :class:`FileProblem` when missing, unreadable or without ``keys``."""
    path = Path(path)
    if not path.is_file():
        raise FileProblem(f"{what} {str(path)!r} does not exist")
    try:
        data = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FileProblem(f"{what} {str(path)!r} is not valid JSON (truncated?): {exc}") from None
    if not isinstance(data, dict):
        raise FileProblem(f"{what} {str(path)!r} holds {type(data).__name__}, not a JSON object")
    missing = [k for k in keys if k not in data]
    if missing:
        raise FileProblem(
            f"{what} {str(path)!r} lacks {', '.join(missing)}: not written by this so3loco "
            f"command, or by an older version"
        )
    return data
