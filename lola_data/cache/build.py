"""Build a dataset's sampling cache from its LeRobot part (videos decoded once, in order).

Each episode's frames are decoded sequentially (one seek per camera per episode), resized
to each of the camera's renditions under one resize policy, and appended; numeric columns are copied into
flat arrays. The cache is built in a temporary folder and renamed into place under the
dataset's seal lock, so readers see the old cache or the new one, and a seal never runs
while a cache describing the previous snapshot is being installed.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from lola_data.cache import freshness, layout
from lola_data.cache.check import damage
from lola_data.cache.resize import POLICIES as RESIZE_POLICIES
from lola_data.cache.resize import fit
from lola_data.errors import StoreError
from lola_data.store import layout as store_layout
from lola_data.store import metadata as md
from lola_data.store import stats as st
from lola_data.store.atomic import FileLock, atomic_write_json, exchange_dirs, fsync_tree
from lola_data.store.reader import DatasetReader, Store


class _JpegWriter:
    def __init__(self, paths: tuple[Path, Path], frames: int, quality: int):
        self.blob, self.idx_path = paths
        self.file = open(self.blob, "wb")
        self.offsets = np.zeros(frames + 1, np.int64)
        self.quality, self.row = quality, 0

    def write(self, frames: np.ndarray) -> None:
        for img in frames:
            ok, buf = cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, self.quality])
            if not ok:
                raise StoreError(f"{self.blob}: JPEG encoding failed at frame row {self.row}")
            self.file.write(buf.tobytes())
            self.offsets[self.row + 1] = self.offsets[self.row] + len(buf)
            self.row += 1

    def close(self) -> None:
        self.file.close()
        np.save(self.idx_path, self.offsets)


class _RawWriter:
    """An .npy file written with pwrite, not through a memory map: the build's resident memory
    stays at one episode instead of growing with the file."""

    def __init__(self, path: Path, frames: int, size: int):
        header = np.lib.format.open_memmap(path, "w+", np.uint8, (frames, 3, size, size))
        self.offset, self.frame_bytes = header.offset, 3 * size * size
        del header  # only the header and the file's length were needed
        self.fd = os.open(path, os.O_WRONLY)
        self.row = 0

    def write(self, frames: np.ndarray) -> None:
        data = np.ascontiguousarray(frames.transpose(0, 3, 1, 2))
        os.pwrite(self.fd, data.tobytes(), self.offset + self.row * self.frame_bytes)
        self.row += len(frames)

    def close(self) -> None:
        os.close(self.fd)


def _camera_frames(reader: DatasetReader, key: str, episode: int, length: int) -> np.ndarray:
    if reader.features[key].is_video:
        return reader.video_frames(episode, key, np.arange(length))
    return reader.frames(episode, columns=[key])[key]


def _vector_column(reader: DatasetReader, key: str) -> int:
    return int(reader.features[key].shape[0]) if key in reader.features else 0


def _write(reader: DatasetReader, tmp: Path, opt: layout.CacheOptions, progress: bool) -> dict:
    frames, episodes = reader.num_frames, reader.num_episodes
    rows = np.array([(ep.from_index, ep.length) for ep in map(reader.episode, range(episodes))], np.int64)
    np.save(tmp / "episodes.npy", rows)
    cams = {layout.camera_name(f.key): f.key for f in reader.features.user if f.is_visual}
    writers: dict[tuple[str, int], _RawWriter | _JpegWriter] = {}
    for cam in cams:
        for size, fmt in opt.renditions(cam).items():
            writers[cam, size] = (_RawWriter(layout.raw_path(tmp, cam, size), frames, size) if fmt == "raw" else
                                  _JpegWriter(layout.jpeg_paths(tmp, cam, size), frames, opt.jpeg_quality))
    dims = {k: _vector_column(reader, k) for k in ("observation.state", "action")}
    state = np.lib.format.open_memmap(tmp / "state.npy", "w+", np.float32, (frames, dims["observation.state"]))
    action = np.lib.format.open_memmap(tmp / "action.npy", "w+", np.float32, (frames, dims["action"]))
    task_index = np.lib.format.open_memmap(tmp / "task_index.npy", "w+", np.int32, (frames,))
    # Which action values were really commanded (AgiBot holds the last command elsewhere): the
    # stream masks the rest out of the loss.
    commanded = None
    if layout.COMMANDED_KEY in reader.features:
        commanded = np.lib.format.open_memmap(tmp / layout.COMMANDED_FILE, "w+", np.bool_, (frames, dims["action"]))

    own = {cam: DatasetReader(reader.root) for cam in cams}  # readers keep LRUs: one per thread

    def one_camera(cam: str, e: int, length: int) -> None:
        imgs = _camera_frames(own[cam], cams[cam], e, length)
        for size in opt.renditions(cam):
            writers[cam, size].write(np.stack([fit(img, size, opt.resize) for img in imgs]))

    numeric = ["task_index"] + [k for k, d in dims.items() if d] + ([layout.COMMANDED_KEY] if commanded is not None else [])
    with ThreadPoolExecutor(max(1, min(4, len(cams)))) as pool:  # PyAV and OpenCV release the GIL
        for e in tqdm(range(episodes), desc=f"cache {reader.name}", unit="ep", disable=not progress):
            start, length = (int(x) for x in rows[e])
            if rows[e, 0] != (rows[e - 1, 0] + rows[e - 1, 1] if e else 0):
                raise StoreError(f"{reader.root}: episode {e} does not start where episode {e - 1} ends")
            futures = [pool.submit(one_camera, cam, e, length) for cam in cams]
            cols = reader.frames(e, columns=numeric)
            task_index[start:start + length] = cols["task_index"]
            if dims["observation.state"]:
                state[start:start + length] = cols["observation.state"]
            if dims["action"]:
                action[start:start + length] = cols["action"]
            if commanded is not None:
                commanded[start:start + length] = cols[layout.COMMANDED_KEY]
            for f in futures:
                f.result()
    for r in own.values():
        r.close()
    for w in writers.values():
        w.close()
    for arr in (state, action, task_index) + ((commanded,) if commanded is not None else ()):
        arr.flush()
    # The writer refuses NaN/inf; an edit after conversion may not. The stream masks them (fill audit).
    non_finite = {k: int(np.count_nonzero(~np.isfinite(a))) for k, a in (("observation.state", state), ("action", action))}
    names = {k: reader.features[k].names if k in reader.features else None for k in dims}
    return {"cameras": {cam: {"key": key, "source_shape": list(reader.features[key].shape[:2]),
                              "renditions": {str(s): f for s, f in opt.renditions(cam).items()}}
                        for cam, key in cams.items()},
            "state_names": names["observation.state"],
            "action_names": names["action"], "frames": frames, "episodes": episodes, "non_finite": non_finite}


def _normalization_stats(root: Path) -> dict:
    """The stats the stream normalizes with, frozen with the arrays they describe."""
    stats = md.read_stats(root)
    return st.to_json({k: stats[k] for k in ("observation.state", "action") if k in stats})


def _check(opt: layout.CacheOptions) -> None:
    for what, f in (("image", opt.image_format), ("history", opt.history_format)):
        if f not in layout.FORMATS:
            raise StoreError(f"cache {what} format {f!r} is not one of {', '.join(layout.FORMATS)}")
    if opt.image_size == opt.history_size:
        raise StoreError(f"cache image and history sizes must differ (both {opt.image_size})")
    if opt.resize not in RESIZE_POLICIES:
        raise StoreError(f"resize policy {opt.resize!r} is not one of {', '.join(RESIZE_POLICIES)}")


def build_cache(dataset_root: str | Path, options: layout.CacheOptions | None = None, *, progress: bool = True,
                force: bool = False) -> dict:
    """Build (or rebuild when stale or built with other options) one dataset's cache; returns its manifest."""
    root = Path(dataset_root)
    opt = options or layout.CacheOptions()
    _check(opt)
    store, name = root.parent, root.name
    lock_dir = store_layout.staging_dir(store, name)
    lock_dir.mkdir(parents=True, exist_ok=True)
    with FileLock(lock_dir / ".lock"):  # no seal may swap the dataset while its cache is built
        final = layout.cache_dir(root)
        sources = freshness.identity(root)
        wanted = {"version": layout.VERSION, "sources": sources, "options": opt.to_json()}
        current = final / layout.MANIFEST
        if current.exists() and not force:
            old = json.loads(current.read_text())
            if all(old.get(k) == v for k, v in wanted.items()) and not damage(root, old):
                return old
        for old_tmp in final.parent.glob(".cache-tmp-*"):
            shutil.rmtree(old_tmp)  # an interrupted build
        tmp = final.parent / f".cache-tmp-{time.time_ns()}"
        tmp.mkdir(parents=True)
        t0 = time.perf_counter()
        reader = DatasetReader(root)
        try:
            manifest = wanted | _write(reader, tmp, opt, progress)
        finally:
            reader.close()
        change = freshness.first_change(sources, freshness.identity(root))
        if change:
            raise StoreError(f"{root}: {change} while its cache was being built; run the build again")
        manifest["stats"] = _normalization_stats(root)
        manifest["build_seconds"] = round(time.perf_counter() - t0, 3)
        manifest["bytes"] = {p.name: p.stat().st_size for p in sorted(tmp.iterdir())}
        atomic_write_json(tmp / layout.MANIFEST, manifest)
        fsync_tree(tmp)
        if final.exists():
            exchange_dirs(tmp, final)
            shutil.rmtree(tmp)
        else:
            tmp.rename(final)
        return manifest


def build_store_cache(store: str | Path, names: list[str] | None = None, options: layout.CacheOptions | None = None,
                      *, progress: bool = True, force: bool = False) -> dict[str, dict]:
    """Build the cache of every dataset in a store (or the named ones)."""
    s = Store(store)
    available = s.dataset_names()
    for n in names or []:
        if n not in available:
            raise StoreError(f"{s.root}: no dataset {n!r} (has {', '.join(available) or 'none'})")
    return {n: build_cache(s.root / n, options, progress=progress, force=force) for n in (names or available)}
