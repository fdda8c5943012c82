"""Output folders one process at a time: claimed with a lock, refused when they hold results.

A command that writes a folder of results (``rollout --out``, ``train --out``, ``paper-fig3
--out``) or a Minari dataset first *claims* it:

* a lock (``fcntl.flock`` on a hidden file) held until the process ends, so a second writer
  is refused with a message naming the folder and the holder's pid. The kernel drops the lock
  when its process dies, ``kill -9`` included: a killed run never leaves a stale lock;
* results already there (the command's ``products``) are refused unless the user asked for
  ``overwrite`` (they are then deleted before the run starts) or ``resume``;
* staging folders (``.NAME.staging-*``) that a killed writer left are deleted: holding the
  lock, this process is the only writer, so any staging folder is debris.

Every file itself is written atomically (:mod:`so3loco.train.io`), so a folder never holds a
half-written file under a final name.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
from collections.abc import Iterable
from dataclasses import asdict
from pathlib import Path

__all__ = [
    "InUse",
    "Claim",
    "claim",
    "claim_name",
    "remove_stale_staging",
    "RUN",
    "config_json",
    "check_resumable",
]

RUN = "run.json"
"""A started training run's settings, written before training (what ``--resume`` checks)."""


class InUse(ValueError):
    """The output is held by another process or holds results the user did not ask to replace."""


class Claim:
    """A held output: the lock's file descriptor, released by :meth:`release` or at exit.

    A command that fails inside the claim (a refused argument, say) leaves nothing it made:
    the lock file it created goes, and the folder too when the claim made it and it is empty.
    """

    def __init__(
        self,
        path: Path,
        fd: int,
        lock_file: Path | None = None,
        made: tuple[Path, ...] = (),
        before: frozenset = frozenset(),
    ):
        self.path = path
        self._fd = fd
        self._lock_file = lock_file  # created by this claim: removed on failure
        self._made = made  # folders this claim created, innermost first
        self._before = before  # what the folder held when claimed

    def release(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)  # closing the descriptor drops the flock
            self._fd = -1

    def discard(self) -> None:
        """Release, removing the lock file and the folders this claim made if they are empty."""
        if self._lock_file is not None and self._fd >= 0:
            self._lock_file.unlink(missing_ok=True)
        self.release()
        for folder in self._made:
            try:
                folder.rmdir()  # only if empty
            except OSError:
                break

    def __enter__(self) -> Claim:
        return self

    def __exit__(self, kind, *exc) -> None:
        if kind is not None and self._nothing_written():
            self.discard()
        else:
            self.release()

    def _nothing_written(self) -> bool:
        lock = self._lock_file
        if lock is None:
            return False
        if not self.path.exists():
            return True  # a named entry (claim_name) that was never written
        if not self.path.is_dir():
            return False
        return set(self.path.iterdir()) <= {*self._before, lock}


def _new_folders(path: Path) -> tuple[Path, ...]:
    """The folders ``path.mkdir(parents=True)`` would create, innermost first."""
    made = []
    while not path.exists():
        made.append(path)
        path = path.parent
    return tuple(made)


def _hold(lock_file: Path, what: str, made: tuple[Path, ...]) -> tuple[int, Path | None]:
    """Lock ``lock_file`` (:func:`_lock`): its descriptor, and the file when this call made it
    (what a failed claim removes). Refused, the folders ``made`` go again if empty."""
    new_lock = not lock_file.exists()
    try:
        fd = _lock(lock_file, what)
    except BaseException:
        Claim(lock_file.parent, -1, None, made).discard()
        raise
    return fd, lock_file if new_lock else None


def _lock(lock_file: Path, what: str) -> int:
    fd = os.open(lock_file, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
        os.close(fd)
        raise InUse(
            f"{what} is in use by another so3loco process (pid {holder}); wait for it to "
            f"finish or pick another name"
        ) from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return fd


def remove_stale_staging(folder: Path, name: str) -> list[Path]:
    """Delete ``folder/.{name}.staging-*`` (call only while holding ``name``'s claim)."""
    removed = []
    for stale in folder.glob(f".{name}.staging-*"):
        if stale.is_dir():
            shutil.rmtree(stale, ignore_errors=True)
        else:
            stale.unlink(missing_ok=True)
        removed.append(stale)
    return removed


def claim(
    path: str | Path,
    products: Iterable[str],
    overwrite: bool = False,
    resume: bool = False,
    what: str | None = None,
    flags: str = "--overwrite",
) -> Claim:
    """Claim the output folder ``path`` for this process.

    ``products``: the names (files or folders under ``path``) a complete or started run leaves.
    Raises :class:`InUse` when another process holds ``path``, or when a product exists and
    neither ``overwrite`` nor ``resume`` is set (the message names ``flags``); with
    ``overwrite`` the products are deleted. The lock file is ``path/.so3loco.lock``.
    """
    path = Path(path)
    what = what or f"output folder {str(path)!r}"
    if path.exists() and not path.is_dir():
        raise InUse(f"{what} exists and is not a folder")
    made = _new_folders(path)
    path.mkdir(parents=True, exist_ok=True)
    before = frozenset(path.iterdir())
    fd, lock_file = _hold(path / ".so3loco.lock", what, made)
    held = Claim(path, fd, lock_file, made, before)
    try:
        found = [name for name in products if (path / name).exists()]
        if found and not (overwrite or resume):
            raise InUse(
                f"{what} already holds results ({', '.join(found)}); pass {flags} to replace "
                f"them, or pick another --out"
            )
        if overwrite:
            for name in found:
                target = path / name
                shutil.rmtree(target) if target.is_dir() else target.unlink()
        for name in products:
            remove_stale_staging(path, name)
        for stale in path.glob(".*.tmp-*"):
            stale.unlink(missing_ok=True)  # temporary files of a killed atomic_write
    except BaseException:
        if held._nothing_written():
            held.discard()
        else:
            held.release()
        raise
    return held


def claim_name(root: Path, name: str, what: str) -> Claim:
    """Lock the entry ``name`` of the shared folder ``root`` (a Minari dataset, say).

    ``name`` may have folders (``so3loco/trot-v0``). The lock file is ``.{last part}.lock``
    beside ``root/name``; stale staging folders of ``name`` there are deleted. Whether
    ``root/name`` may be replaced is the caller's decision. A claim left by an exception
    before ``root/name`` was written removes the lock file it made and the folders it made.
    """
    final = root / name
    made = _new_folders(final.parent)
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, lock_file = _hold(final.parent / f".{final.name}.lock", what, made)
    remove_stale_staging(final.parent, final.name)
    before = frozenset(final.iterdir()) if final.is_dir() else frozenset()
    return Claim(final, fd, lock_file, made, before)


def config_json(cfg) -> dict:
    """A run's settings dataclass as plain JSON values (tuples become lists), with the modules
    ``--import`` brought in (``imports``: the robots its id may need)."""
    from .imports import IMPORTED

    return {**json.loads(json.dumps(asdict(cfg))), "imports": list(IMPORTED)}


def check_resumable(out: Path, cfg, may_grow: str) -> None:
    """The run in ``out`` was started with ``cfg``'s settings, but ``may_grow`` (the budget).

    Raises ``ValueError`` when there is no started run, or naming each setting that differs.
    """
    from .io import read_json

    if not (out / RUN).exists():
        raise ValueError(f"nothing to resume in {str(out)!r}: it holds no started run")
    saved = read_json(out / RUN, "the run's settings", ("config",))["config"]
    given = config_json(cfg)
    differ = [
        f"{k}: run {saved.get(k)!r}, now {given[k]!r}"
        for k in given
        if k not in (may_grow, "out", "imports") and saved.get(k) != given[k]
    ]
    if differ:
        raise ValueError(
            f"--resume continues the run in {str(out)!r} with its own settings, and these "
            f"differ: {'; '.join(differ)}"
        )
