"""Is a sampling cache still what its dataset says? The identity of every file it derives from.

A cache is derived from the dataset's LeRobot part and its provenance: `meta/` (info, stats,
tasks, episodes), `data/`, `videos/` and `lola/source.json`. Its manifest records, per file, the
size and modification time (ns), and for the small metadata files a content digest as well, so an
edit that keeps the size and the time (rare, but `cp -p` does it) is still caught where it
matters most. Opening a cache compares the recorded identities with the files on disk: any file
added, removed or changed makes the cache stale, and the error names the file.

Cost: one `stat` per file plus reading the metadata files (docs/stream.md gives the figures for a
paper-scale store); nothing is read from data or video files.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from lola_data.store import layout as store_layout

# Globs, relative to the dataset root, of everything a cache is built from.
SOURCES = ("meta/*.json", "meta/*.parquet", "meta/episodes/*/*.parquet", "data/*/*.parquet",
           "videos/*/*/*.mp4", store_layout.SOURCE_PATH)
DIGESTED = (store_layout.INFO_PATH, store_layout.STATS_PATH, store_layout.TASKS_PATH, store_layout.SOURCE_PATH)


def _digest(path: Path) -> str:
    return hashlib.sha1(path.read_bytes()).hexdigest()


def identity(dataset_root: Path) -> dict[str, list]:
    """relative path -> [size, mtime_ns] (+ sha1 for the metadata files), for every source file."""
    out: dict[str, list] = {}
    for pattern in SOURCES:
        for p in sorted(dataset_root.glob(pattern)):
            st = os.stat(p)
            rel = p.relative_to(dataset_root).as_posix()
            out[rel] = [st.st_size, st.st_mtime_ns] + ([_digest(p)] if rel in DIGESTED else [])
    return out


def first_change(recorded: dict[str, list], current: dict[str, list]) -> str | None:
    """A short description of the first difference, None when there is none."""
    for rel in sorted(recorded.keys() | current.keys()):
        if rel not in current:
            return f"{rel} was removed"
        if rel not in recorded:
            return f"{rel} was added"
        if recorded[rel] != current[rel]:
            return f"{rel} changed"
    return None
