"""Repair of a damaged sampling cache in place: only the episodes whose bytes fail their CRCs.

`cache build --verify` reads every checksum (checksums.py); each bad piece maps to an episode,
and only that episode is rendered again, by the build's own code (render.py). The new bytes are
written over the old ones only when each piece's CRC is the one the build recorded, so a repair
restores the build's exact bytes and never writes anything else. A repaired piece is written
with pwrite in place: a reader sees the damaged bytes (refused by their CRC), the repaired ones,
or a torn mix (refused too), never wrong data; a killed repair is finished by the next run.

Rejected: rebuilding the whole cache on any damage, as before. At the paper's scale that is tens
of CPU-hours for 16 flipped bytes. The cost of the repair is one read of the dataset's cache
(the verification) plus one episode's decode per damaged episode.

Anything that is not a bad piece (a header, an offset table, a piece table, episodes.npy) or
an episode whose new render differs from the recorded CRCs (another FFmpeg or OpenCV than the
build's), or a damaged file the render does not produce, raises `Unrepairable`, and the build starts over.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from lola_data.cache import checksums, frame_stats, layout, render
from lola_data.store.reader import DatasetReader


class Unrepairable(Exception):
    """The damage is not confined to pieces that a render can reproduce: rebuild instead."""


def _damaged(cache: Path, manifest: dict) -> dict[int, set[str]]:
    """episode -> names of the files with a bad piece in it."""
    structural = checksums.structural_damage(cache, manifest)
    if structural:
        raise Unrepairable(structural[0])
    episodes = np.load(cache / "episodes.npy")
    out: dict[int, set[str]] = {}
    for name, idx in checksums.bad_pieces(cache, manifest).items():
        for e in checksums.episodes_of({name: idx}, manifest, episodes).tolist():
            out.setdefault(e, set()).add(name)
    return out


def _pieces(reader: DatasetReader, manifest: dict, e: int, *, first: int, length: int, names: set[str]) -> dict[str, list[bytes]]:
    """file name -> the episode's pieces as the build writes them, for the named files only."""
    opt, out = manifest["options"], {}
    for cam, c in manifest["cameras"].items():
        renditions = {int(s): f for s, f in c["renditions"].items()}
        stats_file = frame_stats.path(Path(), cam).name
        measured = frame_stats.source_size(renditions)
        sizes = {s: f for s, f in renditions.items()
                 if render.frame_file(cam, s, f) in names or (s == measured and stats_file in names)}
        if not sizes:
            continue
        for size, imgs in render.renditions(reader, c["key"], e, length=length, sizes=sizes, policy=opt["resize"]).items():
            name = render.frame_file(cam, size, sizes[size])
            if name in names:
                out[name] = ([f.tobytes() for f in render.channel_first(imgs)] if sizes[size] == "raw" else
                             [render.encode_jpeg(img, opt["jpeg_quality"], f"{name}: frame row {first + k}")
                              for k, img in enumerate(imgs)])
            if size == measured and stats_file in names:
                out[stats_file] = [frame_stats.episode_stats(imgs).tobytes()]
    numeric = {n: k for n, k in (("task_index.npy", "task_index"), ("state.npy", "observation.state"),
                                 ("action.npy", "action"), (layout.COMMANDED_FILE, layout.COMMANDED_KEY)) if n in names}
    if numeric:
        present = [k for k in numeric.values() if k in reader.features]
        cols = reader.frames(e, columns=present)
        cache = layout.cache_dir(reader.root)
        for name, key in numeric.items():
            like = np.load(cache / name, mmap_mode="r")
            rows = cols[key] if key in cols else np.zeros((length,) + like.shape[1:], like.dtype)
            out[name] = [np.ascontiguousarray(rows, like.dtype).tobytes()]
    return out


def repair(dataset_root: Path, manifest: dict) -> list[int]:
    """Re-render the damaged episodes of a cache in place; return them (empty: nothing damaged)."""
    cache = layout.cache_dir(dataset_root)
    damaged = _damaged(cache, manifest)
    if not damaged:
        return []
    episodes = np.load(cache / "episodes.npy")
    files = manifest["checksums"]["files"]
    writes: list[tuple[str, int, bytes]] = []
    reader = DatasetReader(dataset_root)
    try:
        for e, names in sorted(damaged.items()):
            first, length = (int(x) for x in episodes[e])
            rendered = _pieces(reader, manifest, e, first=first, length=length, names=names)
            if names - rendered.keys():  # a file the render does not produce: never report it repaired
                raise Unrepairable(f"{sorted(names - rendered.keys())[0]}: episode {e} has no render to restore it")
            for name, pieces in rendered.items():
                table = np.load(cache / files[name]["table"], mmap_mode="r")
                starts, ends = checksums.ranges(cache, name, files[name], episodes=episodes,
                                                frames=int(manifest["frames"]))
                at = [e] if files[name]["piece"] == checksums.EPISODE else range(first, first + length)
                for k, piece in zip(at, pieces):
                    if checksums.crc(piece) != table[k] or len(piece) != ends[k] - starts[k]:
                        raise Unrepairable(f"{name}: episode {e} rendered again differs from the build's bytes")
                    writes.append((name, int(starts[k]), piece))
    finally:
        reader.close()
    for name in sorted({w[0] for w in writes}):
        fd = os.open(cache / name, os.O_WRONLY)
        try:
            for _, offset, piece in (w for w in writes if w[0] == name):
                os.pwrite(fd, piece, offset)
            os.fsync(fd)
        finally:
            os.close(fd)
    return sorted(damaged)
