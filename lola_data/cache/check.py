"""Damage to a sampling cache's own files: missing or resized files, broken headers and JPEG
offset tables, frames that no longer decode, bytes that fail their CRCs. Freshness (is the cache
still what the dataset says?) is `freshness.py`; this is whether the cache's bytes are still what
its build wrote.

The quick check reads every file's size, .npy header and offset table and decodes a spread of
frames per JPEG stream; `deep` adds every CRC (checksums.py), which reads the whole cache once.
Deep does not decode every frame: bytes that match the CRC the build recorded are the bytes the
build encoded from pixels, and decode as they did then. Decoding all would cost about 0.3 ms per
224 frame, 10+ CPU-hours at the paper's scale, to learn nothing the CRC does not say.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np

from lola_data.cache import checksums, freshness, layout

QUICK_DECODES = 16  # frames decoded per JPEG stream by the quick check, spread evenly


def _jpeg_damage(cache: Path, camera: str, size: int, frames: int) -> str | None:
    blob, idx = layout.jpeg_paths(cache, camera, size)
    offsets = np.load(idx)
    if offsets.shape != (frames + 1,) or offsets[0] != 0 or np.any(np.diff(offsets) <= 0):
        return f"{idx.name}: the offset table does not describe {frames} frames"
    if offsets[-1] != os.path.getsize(blob):
        return f"{blob.name}: {os.path.getsize(blob)} bytes, its offset table says {int(offsets[-1])}"
    rows = np.unique(np.linspace(0, frames - 1, QUICK_DECODES).astype(np.int64))
    with open(blob, "rb") as fh:
        for row in rows:
            fh.seek(int(offsets[row]))
            buf = np.frombuffer(fh.read(int(offsets[row + 1] - offsets[row])), np.uint8)
            img = cv2.imdecode(buf, cv2.IMREAD_COLOR_RGB)
            if img is None or img.shape[:2] != (size, size):
                return f"{blob.name}: frame row {int(row)} does not decode to {size}x{size}"
    return None


def staleness(dataset_root: Path, manifest: dict, *, deep: bool = False) -> str | None:
    """Why the cache no longer describes its dataset (another format version, a changed source
    file), None while it does. `deep` reads every source file (freshness.py)."""
    if manifest.get("version") != layout.VERSION:
        return f"cache version {manifest.get('version')} is not {layout.VERSION}"
    change = freshness.verify(dataset_root, layout.cache_dir(dataset_root), manifest["sources"], deep=deep)
    return f"stale sampling cache: {change} since it was built" if change else None


def size_mismatches(cache: Path, manifest: dict) -> list[tuple[str, str]]:
    """(file name, what is there: "N bytes" or "missing") of every cache file whose size is not
    the one its build wrote: one stat per file."""
    out = []
    for name, size in manifest.get("bytes", {}).items():
        path = cache / name
        if not path.exists() or path.stat().st_size != size:
            out.append((name, f"{path.stat().st_size} bytes" if path.exists() else "missing"))
    return out


def damage(dataset_root: Path, manifest: dict, *, deep: bool = False) -> list[str]:
    """What is wrong with the cache files of one dataset (empty when nothing is)."""
    cache = layout.cache_dir(dataset_root)
    problems = [f"{name}: {found}, the build wrote {manifest['bytes'][name]} bytes"
                for name, found in size_mismatches(cache, manifest)]
    if problems:
        return problems
    problems = [f"{name}: its .npy header fails its CRC-32C check" for name, e in manifest["checksums"]["files"].items()
                if "header" in e and checksums.header_crc(cache / name, e["header"][0]) != e["header"]]
    if problems:
        return problems
    frames = int(manifest["frames"])
    for camera, c in manifest["cameras"].items():
        for size, fmt in c["renditions"].items():
            if fmt == "jpeg":
                problem = _jpeg_damage(cache, camera, int(size), frames)
            else:
                shape = np.load(layout.raw_path(cache, camera, int(size)), mmap_mode="r").shape
                problem = None if shape == (frames, 3, int(size), int(size)) else \
                    f"{layout.raw_path(cache, camera, int(size)).name}: shape {shape}"
            if problem:
                problems.append(problem)
    return problems or (_checksum_damage(cache, manifest) if deep else [])


def _checksum_damage(cache: Path, manifest: dict) -> list[str]:
    problems = checksums.structural_damage(cache, manifest)
    if problems:
        return problems
    episodes = np.load(cache / "episodes.npy")
    for name, idx in checksums.bad_pieces(cache, manifest).items():
        eps = checksums.episodes_of({name: idx}, manifest, episodes)
        where = f"episode {_few(eps)}"
        if manifest["checksums"]["files"][name]["piece"] != checksums.EPISODE:
            where = f"frame row {_few(idx)} ({where})"
        problems.append(f"{name}: {where} fails its CRC-32C check")
    return problems


def _few(values: np.ndarray) -> str:
    shown = ", ".join(map(str, values[:5].tolist()))
    return shown + (f" and {len(values) - 5} more" if len(values) > 5 else "")


def repair_command(dataset_root: Path, manifest: dict) -> str:
    """The `cache build` command that repairs only the damaged episodes (repair.py)."""
    return layout.rebuild_command(dataset_root, manifest.get("options"), repair=True)


def cache_state(dataset_root: Path, *, deep: bool = False) -> tuple[str, str | None]:
    """("absent" | "fresh" | "stale" | "damaged", what is wrong and how to rebuild, or None)."""
    path = layout.cache_dir(dataset_root) / layout.MANIFEST
    if not path.exists():
        return "absent", None
    manifest = json.loads(path.read_text())
    rebuild = f"run `{layout.rebuild_command(dataset_root, manifest.get('options'))}`"
    stale = staleness(dataset_root, manifest, deep=deep)
    if stale:
        return "stale", f"{stale}; {rebuild}"
    problems = damage(dataset_root, manifest, deep=deep)
    if problems:
        return "damaged", f"damaged sampling cache: {'; '.join(problems[:3])}; run `{repair_command(dataset_root, manifest)}`"
    return "fresh", None
