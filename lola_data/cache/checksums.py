"""Checksums of a sampling cache's own bytes, one per piece a reader fetches.

Every cache file is cut into pieces by one rule per kind of file, and each piece has a CRC-32C
(the digest of freshness.py, for the same reason: disk speed on one core):

  frame arrays  <camera>.<size>.u8.npy   one piece per frame row (what a history read copies)
  JPEG streams  <camera>.<size>.jpg      one piece per frame, bounded by the offset table
  numeric       state, action, task_index, action_commanded   one piece per episode's rows
  camera stats  <camera>.stats.npy     one piece per episode's rows, like the numeric arrays
  small files   episodes.npy, *.jpg.idx.npy, the tables themselves   one piece, the whole file
  .npy headers  (every array above)      one piece, bytes 0 .. the data offset

A piece's byte range follows from the file alone (`ranges`): rows are `header + r * row_bytes`,
episodes are their first row and length from `episodes.npy`, JPEG frames are the offset table.
So a reader that fetches byte ranges (a remote object, a page of a memory map) verifies exactly
the bytes it fetched, nothing more: the stream checks every frame it copies or decodes and each
episode's numeric rows once per process (read.py). The tables are `<file>.crc32c.npy`, uint32,
one entry per piece; the manifest holds the header and whole-file CRCs.

Rejected: fixed-size blocks (say 64 KiB) for every file, one rule for all. A 224 JPEG frame is
10-20 KB, so verifying one frame would read 4-8x the bytes it needs, and a 25-frame history would
straddle blocks; the per-piece tables cost 4 bytes per frame and file, about 0.1% of the cache.
"""

from __future__ import annotations

import mmap
import os
from pathlib import Path

import crc32c
import numpy as np
from tqdm import tqdm

from lola_data.cache.freshness import digest

ALGORITHM = "crc32c"
ROW, FRAME, EPISODE, FILE = "row", "frame", "episode", "file"


def table_name(name: str) -> str:
    return f"{name}.crc32c.npy"


def crc(data) -> int:
    """CRC-32C of a bytes-like object or a numpy array (copied only when not contiguous)."""
    if isinstance(data, np.ndarray) and not data.flags.c_contiguous:
        data = np.ascontiguousarray(data)
    return crc32c.crc32c(data)


def header_length(path: Path) -> int:
    with open(path, "rb") as fh:
        major, _ = np.lib.format.read_magic(fh)
        (np.lib.format.read_array_header_1_0 if major == 1 else np.lib.format.read_array_header_2_0)(fh)
        return fh.tell()


def header_crc(path: Path, length: int | None = None) -> list[int]:
    """[length, CRC] of an .npy header: parsed at build, the recorded length when verifying (a
    damaged header may not parse)."""
    n = header_length(path) if length is None else length
    with open(path, "rb") as fh:
        return [n, crc32c.crc32c(fh.read(n))]


def describe(cache: Path, tables: dict[str, tuple[str, np.ndarray]]) -> dict:
    """The manifest's "checksums" section for a just-written cache folder: saves each file's
    piece table (name -> (piece kind, uint32 CRCs)) and records headers and whole-file CRCs."""
    files: dict[str, dict] = {}
    for name, (piece, sums) in sorted(tables.items()):
        table = cache / table_name(name)
        np.save(table, np.asarray(sums, np.uint32))
        files[name] = {"piece": piece, "table": table.name}
        if name.endswith(".npy"):
            files[name]["header"] = header_crc(cache / name)
    for p in sorted(cache.iterdir()):
        if p.name not in files and p.name != "manifest.json":
            files[p.name] = {"piece": FILE, "crc32c": digest(p)}
    return {"algorithm": ALGORITHM, "files": files}


def ranges(cache: Path, name: str, entry: dict, *, episodes: np.ndarray, frames: int) -> tuple[np.ndarray, np.ndarray]:
    """(start, end) byte offsets of every piece of one cache file, in table order."""
    size = os.path.getsize(cache / name)
    if entry["piece"] == FILE:
        return np.array([0], np.int64), np.array([size], np.int64)
    if entry["piece"] == FRAME:
        offsets = np.load(cache / f"{name}.idx.npy").astype(np.int64)
        return offsets[:-1], offsets[1:]
    head = int(entry["header"][0])
    row_bytes = (size - head) // frames if frames else 0
    if entry["piece"] == ROW:
        starts = head + np.arange(frames, dtype=np.int64) * row_bytes
        return starts, starts + row_bytes
    starts = head + episodes[:, 0].astype(np.int64) * row_bytes
    return starts, starts + episodes[:, 1].astype(np.int64) * row_bytes


def structural_damage(cache: Path, manifest: dict) -> list[str]:
    """Problems that make a file's pieces unreadable as such: a header, a piece table or a
    whole small file whose CRC is not the recorded one. Empty when none."""
    problems = []
    files = manifest["checksums"]["files"]
    for name, entry in files.items():
        path = cache / name
        if entry["piece"] == FILE:
            if digest(path) != entry["crc32c"]:
                problems.append(f"{name}: fails its CRC-32C check")
        elif "header" in entry and header_crc(path, entry["header"][0]) != entry["header"]:
            problems.append(f"{name}: its .npy header fails its CRC-32C check")
    return problems


def bad_pieces(cache: Path, manifest: dict) -> dict[str, np.ndarray]:
    """file name -> indices of the pieces whose bytes fail their CRC (files with none left out).
    Reads every byte of the cache once, file by file (a progress bar on a terminal); call after
    `structural_damage` is empty."""
    episodes = np.load(cache / "episodes.npy")
    frames = int(manifest["frames"])
    out = {}
    files = {n: e for n, e in manifest["checksums"]["files"].items() if e["piece"] != FILE}
    total = sum(os.path.getsize(cache / n) for n in files)
    bar = tqdm(total=total, unit="B", unit_scale=True, desc=f"verify {cache.parent.parent.name}", disable=None)
    for name, entry in files.items():
        bar.update(os.path.getsize(cache / name))
        table = np.load(cache / entry["table"]).tolist()
        starts, ends = ranges(cache, name, entry, episodes=episodes, frames=frames)
        with open(cache / name, "rb") as fh:
            if os.fstat(fh.fileno()).st_size == 0:
                continue
            with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as m:
                m.madvise(mmap.MADV_SEQUENTIAL)
                view = memoryview(m)  # slices of a memoryview copy nothing
                bad = [i for i, (s, e) in enumerate(zip(starts.tolist(), ends.tolist()))
                       if crc32c.crc32c(view[s:e]) != table[i]]
                view.release()
        if bad:
            out[name] = np.array(bad, np.int64)
    bar.close()
    return out


def episodes_of(pieces: dict[str, np.ndarray], manifest: dict, episodes: np.ndarray) -> np.ndarray:
    """The episodes that hold the given bad pieces (rows and frames mapped by episodes.npy)."""
    hit = set()
    ends = episodes[:, 0] + episodes[:, 1]
    for name, idx in pieces.items():
        if manifest["checksums"]["files"][name]["piece"] == EPISODE:
            hit.update(idx.tolist())
        else:
            hit.update(np.searchsorted(ends, idx, side="right").tolist())
    return np.array(sorted(hit), np.int64)
