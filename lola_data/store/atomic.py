"""The few filesystem primitives that make every store change all-or-nothing.

- `atomic_write`: write to a temporary name beside the target, fsync, rename over it.
- `exchange_dirs`: swap two directories in one step (Linux `renameat2(RENAME_EXCHANGE)`), so a
  reader sees the old snapshot or the new one and nothing in between. Where the kernel or
  filesystem lacks it we fall back to two renames and `recover_swap` finishes the job on the
  next open.
- `remove_tree`: delete a folder so that it is whole or gone from its name at every instant
  (renamed to a `.trash-` name first); `clear_trash` finishes what a killed run left.
- `FileLock`: an advisory `flock` that serializes sealers across processes (and Ray workers on
  one host); the kernel drops it when a holder dies, even by SIGKILL.
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import json
import os
import shutil
from pathlib import Path
from typing import Any
from uuid import uuid4

from lola_data.store.crash_points import crash_point

_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


def fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    fsync_dir(path.parent)


def atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write(path, (json.dumps(obj, indent=4) + "\n").encode())


def fsync_tree(root: Path) -> None:
    """Flush every new file and every directory under root.

    A file with more than one link is a hard link to a file of an earlier snapshot, flushed
    when it was first written; only its directory entry is new, and fsync_dir covers that.
    """
    for dirpath, _dirnames, filenames in os.walk(root):
        for name in filenames:
            path = os.path.join(dirpath, name)
            if os.stat(path).st_nlink > 1:
                continue
            fd = os.open(path, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        fsync_dir(Path(dirpath))


TRASH_PREFIX = ".trash-"


def remove_tree(path: Path) -> None:
    """Delete a folder; a crash at any instant leaves it complete under its name or not there.

    `shutil.rmtree` alone deletes file by file, so a kill can leave a half-deleted folder under
    its real name (a staged episode without its manifest). Renaming is one step; what a kill
    leaves under the trash name is cleared by `clear_trash`.
    """
    if not path.exists():
        return
    trash = path.with_name(f"{TRASH_PREFIX}{path.name}-{uuid4().hex[:8]}")
    os.rename(path, trash)
    crash_point("remove_tree.renamed")
    shutil.rmtree(trash)


def clear_trash(folder: Path) -> int:
    """Finish the removals that killed runs left in `folder`; returns how many."""
    if not folder.is_dir():
        return 0
    leftovers = [p for p in folder.iterdir() if p.name.startswith(TRASH_PREFIX)]
    for p in leftovers:
        shutil.rmtree(p, ignore_errors=True)
    return len(leftovers)


def _renameat2_exchange(a: Path, b: Path) -> bool:
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(a))


def exchange_dirs(new: Path, current: Path) -> None:
    """Make `new` visible at `current`; afterwards the previous contents are at `new`."""
    if not current.exists():
        os.rename(new, current)
    elif not _renameat2_exchange(new, current):
        old = new.with_name(new.name + ".old")
        os.rename(current, old)
        os.rename(new, current)
        os.rename(old, new)
    fsync_dir(current.parent)


def recover_swap(new: Path, current: Path) -> None:
    """Finish or undo a fallback swap that a crash interrupted (see `exchange_dirs`)."""
    old = new.with_name(new.name + ".old")
    if old.exists() and not current.exists():
        if new.exists():
            os.rename(new, current)  # the crash came between the two renames: roll forward
        else:
            os.rename(old, current)
    if old.exists():
        remove_tree(old)


class FileLock:
    def __init__(self, path: Path):
        self.path = path
        self._fd: int | None = None

    def __enter__(self) -> "FileLock":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        fcntl.flock(self._fd, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc: object) -> None:
        assert self._fd is not None
        fcntl.flock(self._fd, fcntl.LOCK_UN)
        os.close(self._fd)
        self._fd = None
