"""Is a sampling cache still what its dataset says? Decided by the content of every source file.

A cache is derived from the dataset's LeRobot part and its provenance: `meta/` (info, stats,
tasks, episodes), `data/`, `videos/` and `lola/source.json`. Its build records, per file, the
size, the modification and change times (ns) and a CRC-32C of the whole file.

The rule at every open: a file whose (size, mtime, ctime) is the recorded one, or one already
verified under that identity (the memo below), is taken as unchanged without reading it; a file
of another size has changed; a file of the same size with other times is read and its CRC
decides. ctime is what catches an edit whose mtime was put back with `os.utime`: no user call
sets ctime, every write and `utime` moves it. The small metadata files (info, stats, tasks,
source) are read at every open whatever their times say. `deep` reads every file.

A copy (`cp -r`, a download, `rsync` without `-t`) gives identical bytes new times: the first
open reads each file once, finds the recorded CRC, and remembers the new identity in
`verified.json` beside the manifest, written atomically and keyed by the manifest's own CRC,
so the next open is one `stat` per file again. The memo is a convenience: where it cannot be
written (a read-only store) each open verifies again and says so.

Digest: CRC-32C (the `crc32c` package, hardware instructions, already a dependency for TFRecord
framing), several GB/s per core (benchmarks/results/freshness*.json), so verifying by content runs
at disk speed. Rejected: blake2b or SHA-256 from hashlib, 5-10x slower on the same core in the same
runs: at the paper's scale that turns a copied store's one-time check from disk-bound minutes into
CPU-hours, and their resistance to forged collisions buys nothing against accidental edits and bit
rot, which a 32-bit CRC misses with probability 2^-32 per changed file. CRC-32C is also the
checksum GCS stores for every object and one S3 computes on upload.
"""

from __future__ import annotations

import glob
import json
import mmap
import os
import sys
from pathlib import Path

import crc32c

from lola_data.store import layout as store_layout
from lola_data.store.atomic import atomic_write_json

# Globs, relative to the dataset root, of everything a cache is built from.
SOURCES = ("meta/*.json", "meta/*.parquet", "meta/episodes/*/*.parquet", "data/*/*.parquet",
           "videos/*/*/*.mp4", store_layout.SOURCE_PATH)
ALWAYS_READ = (store_layout.INFO_PATH, store_layout.STATS_PATH, store_layout.TASKS_PATH, store_layout.SOURCE_PATH)
MEMO = "verified.json"
_MAP_FROM = 1 << 20


def digest(path: Path | str) -> int:
    """CRC-32C of a whole file. Large files through a read-only map: no copy into Python (1.5-2x
    the rate of reading into buffers, measured), read ahead sequentially; small ones by one read,
    cheaper than setting up a map."""
    with open(path, "rb") as fh:
        if os.fstat(fh.fileno()).st_size < _MAP_FROM:
            return crc32c.crc32c(fh.read())
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as m:
            m.madvise(mmap.MADV_SEQUENTIAL)
            return crc32c.crc32c(m)


def _stat(path: str) -> list[int]:
    st = os.stat(path)
    return [st.st_size, st.st_mtime_ns, st.st_ctime_ns]


def _sources(dataset_root: Path) -> dict[str, str]:
    """relative path -> path of every source file. Strings, not Path objects: 4x faster on 5,000 files."""
    root = str(dataset_root)
    return {rel: os.path.join(root, rel) for pattern in SOURCES for rel in sorted(glob.glob(pattern, root_dir=root))}


def identity(dataset_root: Path) -> dict[str, list[int]]:
    """relative path -> [size, mtime_ns, ctime_ns, crc32c] of every source file: the build's record."""
    return {rel: _stat(p) + [digest(p)] for rel, p in _sources(dataset_root).items()}


def stat_identity(dataset_root: Path) -> dict[str, list[int]]:
    """relative path -> [size, mtime_ns, ctime_ns]: the cheap look, one `stat` per file."""
    return {rel: _stat(p) for rel, p in _sources(dataset_root).items()}


def first_change(recorded: dict[str, list], current: dict[str, list]) -> str | None:
    """The first file added, removed or of another (size, mtime, ctime); None when there is none.
    For a build's check that nothing moved while it read: no file is read here."""
    for rel in sorted(recorded.keys() | current.keys()):
        if rel not in current:
            return f"{rel} was removed"
        if rel not in recorded:
            return f"{rel} was added"
        if recorded[rel][:3] != current[rel][:3]:
            return f"{rel} changed"
    return None


def manifest_key(cache_dir: Path) -> int:
    """The CRC of the manifest's bytes: which build a memo vouches for."""
    return digest(cache_dir / "manifest.json")


def _read_memo(cache_dir: Path, key: int) -> dict[str, list[int]]:
    try:
        memo = json.loads((cache_dir / MEMO).read_text())
    except (OSError, ValueError):
        return {}  # none yet, or torn by a crash: only costs a re-read of the files it named
    return memo.get("seen", {}) if memo.get("manifest_crc32c") == key else {}


def _write_memo(cache_dir: Path, key: int, seen: dict[str, list[int]]) -> None:
    try:
        atomic_write_json(cache_dir / MEMO, {"manifest_crc32c": key, "seen": seen})
    except OSError as exc:
        print(f"lola-data: warning: {cache_dir}: cannot remember {len(seen)} source files verified by content "
              f"({exc.strerror or exc}); the next open reads them again", file=sys.stderr)


def verify(dataset_root: Path, cache_dir: Path, recorded: dict[str, list], *, deep: bool = False) -> str | None:
    """Why the sources are no longer those the cache was built from (naming the first file), or
    None. Files whose times alone moved are read once and remembered (module docstring)."""
    key = manifest_key(cache_dir)
    memo = _read_memo(cache_dir, key)
    current = stat_identity(dataset_root)
    learned = {}
    for rel in sorted(recorded.keys() | current.keys()):
        if rel not in current:
            return f"{rel} was removed"
        if rel not in recorded:
            return f"{rel} was added"
        now, then = current[rel], recorded[rel]
        if now[0] != then[0]:
            return f"{rel} changed (size {then[0]} -> {now[0]} bytes)"
        if not deep and rel not in ALWAYS_READ and (now == then[:3] or now == memo.get(rel)):
            continue
        if digest(dataset_root / rel) != then[3]:
            return f"{rel} changed (same size, other content)"
        if now != then[:3] and now != memo.get(rel):
            learned[rel] = now
    if learned:
        _write_memo(cache_dir, key, memo | learned)
    return None
