"""Cold-cache measurements: evict files from the page cache, check how much of them is still
resident, and count the bytes a process really read from storage.

Eviction is `posix_fadvise(DONTNEED)`, which drops a file's clean pages unless some process
maps them, so `resident_bytes` (mincore) is read afterwards to show that the run starts cold.
"""

from __future__ import annotations

import ctypes
import mmap
import os
from pathlib import Path
from typing import Iterable

_libc = ctypes.CDLL("libc.so.6", use_errno=True)
_libc.mmap.restype = ctypes.c_void_p
_libc.mmap.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_long]
_libc.munmap.argtypes = [ctypes.c_void_p, ctypes.c_size_t]
_libc.mincore.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_char_p]
PAGE = os.sysconf("SC_PAGE_SIZE")


def files_under(*roots: Path) -> list[Path]:
    return sorted(p for r in roots for p in Path(r).rglob("*") if p.is_file())


def evict(paths: Iterable[Path]) -> None:
    for p in paths:
        fd = os.open(p, os.O_RDONLY)
        try:
            os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
        finally:
            os.close(fd)


def resident_bytes(paths: Iterable[Path]) -> tuple[int, int]:
    """(bytes of these files in the page cache, their total size)."""
    resident = total = 0
    for p in paths:
        size = p.stat().st_size
        total += size
        if size == 0:
            continue
        fd = os.open(p, os.O_RDONLY)
        try:
            addr = _libc.mmap(None, size, mmap.PROT_READ, mmap.MAP_SHARED, fd, 0)
            if addr in (None, ctypes.c_void_p(-1).value):
                raise OSError(ctypes.get_errno(), f"mmap {p}")
            pages = -(-size // PAGE)
            vec = ctypes.create_string_buffer(pages)
            try:
                if _libc.mincore(addr, size, vec) != 0:
                    raise OSError(ctypes.get_errno(), f"mincore {p}")
                resident += sum(b & 1 for b in vec.raw) * PAGE
            finally:
                _libc.munmap(addr, size)
        finally:
            os.close(fd)
    return min(resident, total), total


def read_bytes() -> int:
    """Bytes this process has caused to be read from storage (page-cache misses, not hits)."""
    for line in Path("/proc/self/io").read_text().splitlines():
        if line.startswith("read_bytes:"):
            return int(line.split()[1])
    raise OSError("/proc/self/io has no read_bytes")
