"""Build a dataset's sampling cache from its LeRobot part (videos decoded once, in order).

Each episode's frames are decoded sequentially (one seek per camera per episode), resized
to each of the camera's renditions under one resize policy, and appended; numeric columns are copied into
flat arrays. The cache is built in a temporary folder and renamed into place under the
dataset's seal lock, so readers see the old cache or the new one, and a seal never runs
while a cache describing the previous snapshot is being installed.

Every source file is digested first (freshness.py) and every piece written gets its CRC as it
is written (checksums.py). A cache that is fresh and intact is kept; with `verify` its damaged
episodes are repaired in place (repair.py) instead of rebuilding it all.
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from tqdm import tqdm

from lola_data.cache import checksums, frame_stats, freshness, layout, render
from lola_data.cache.check import damage
from lola_data.cache.repair import Unrepairable, repair
from lola_data.cache.resize import POLICIES as RESIZE_POLICIES
from lola_data.errors import StoreError
from lola_data.store import layout as store_layout
from lola_data.store import metadata as md
from lola_data.store import stats as st
from lola_data.store.atomic import FileLock, atomic_write_json, exchange_dirs, fsync_tree
from lola_data.store.reader import DatasetReader, Store


def _vector_column(reader: DatasetReader, key: str) -> int:
    return int(reader.features[key].shape[0]) if key in reader.features else 0


def _write(reader: DatasetReader, tmp: Path, opt: layout.CacheOptions, progress: bool) -> dict:
    frames, episodes = reader.num_frames, reader.num_episodes
    rows = np.array([(ep.from_index, ep.length) for ep in map(reader.episode, range(episodes))], np.int64)
    np.save(tmp / "episodes.npy", rows)
    cams = {layout.camera_name(f.key): f.key for f in reader.features.user if f.is_visual}
    writers: dict[tuple[str, int], render.RawWriter | render.JpegWriter] = {}
    for cam in cams:
        for size, fmt in opt.renditions(cam).items():
            writers[cam, size] = (render.RawWriter(layout.raw_path(tmp, cam, size), frames, size) if fmt == "raw" else
                                  render.JpegWriter(layout.jpeg_paths(tmp, cam, size), frames, opt.jpeg_quality))
    dims = {k: _vector_column(reader, k) for k in ("observation.state", "action")}
    state = np.lib.format.open_memmap(tmp / "state.npy", "w+", np.float32, (frames, dims["observation.state"]))
    action = np.lib.format.open_memmap(tmp / "action.npy", "w+", np.float32, (frames, dims["action"]))
    task_index = np.lib.format.open_memmap(tmp / "task_index.npy", "w+", np.int32, (frames,))
    # Which action values were really commanded (AgiBot holds the last command elsewhere): the
    # stream masks the rest out of the loss.
    commanded = None
    if layout.COMMANDED_KEY in reader.features:
        commanded = np.lib.format.open_memmap(tmp / layout.COMMANDED_FILE, "w+", np.bool_, (frames, dims["action"]))

    numeric_files = {"task_index.npy": task_index, "state.npy": state, "action.npy": action}
    if commanded is not None:
        numeric_files[layout.COMMANDED_FILE] = commanded
    # the doctor's camera statistics, taken from the frames rendered here (frame_stats.py)
    stats = {cam: np.lib.format.open_memmap(frame_stats.path(tmp, cam), "w+", np.float64,
                                            (frames, len(frame_stats.COLUMNS))) for cam in cams}
    stats_files = {cam: frame_stats.path(tmp, cam).name for cam in cams}
    episode_crcs = {name: np.zeros(episodes, np.uint32) for name in [*numeric_files, *stats_files.values()]}
    own = {cam: DatasetReader(reader.root) for cam in cams}  # readers keep LRUs: one per thread

    def one_camera(cam: str, e: int, start: int, length: int) -> None:
        sizes = opt.renditions(cam)
        for size, imgs in render.renditions(own[cam], cams[cam], e, length=length, sizes=sizes,
                                            policy=opt.resize).items():
            writers[cam, size].write(imgs)
            if size == frame_stats.source_size(sizes):
                stats[cam][start:start + length] = frame_stats.episode_stats(imgs)

    numeric = ["task_index"] + [k for k, d in dims.items() if d] + ([layout.COMMANDED_KEY] if commanded is not None else [])
    with ThreadPoolExecutor(max(1, min(4, len(cams)))) as pool:  # PyAV and OpenCV release the GIL
        for e in tqdm(range(episodes), desc=f"cache {reader.name}", unit="ep", disable=not progress):
            start, length = (int(x) for x in rows[e])
            if rows[e, 0] != (rows[e - 1, 0] + rows[e - 1, 1] if e else 0):
                raise StoreError(f"{reader.root}: episode {e} does not start where episode {e - 1} ends")
            futures = [pool.submit(one_camera, cam, e, start, length) for cam in cams]
            cols = reader.frames(e, columns=numeric)
            task_index[start:start + length] = cols["task_index"]
            if dims["observation.state"]:
                state[start:start + length] = cols["observation.state"]
            if dims["action"]:
                action[start:start + length] = cols["action"]
            if commanded is not None:
                commanded[start:start + length] = cols[layout.COMMANDED_KEY]
            for name, arr in numeric_files.items():
                episode_crcs[name][e] = checksums.crc(arr[start:start + length])
            for f in futures:
                f.result()
            for cam, arr in stats.items():
                episode_crcs[stats_files[cam]][e] = checksums.crc(arr[start:start + length])
    for r in own.values():
        r.close()
    for w in writers.values():
        w.close()
    for arr in [*numeric_files.values(), *stats.values()]:
        arr.flush()
    tables = {name: (checksums.EPISODE, sums) for name, sums in episode_crcs.items()}
    for (cam, size), w in writers.items():
        fmt = opt.renditions(cam)[size]
        tables[render.frame_file(cam, size, fmt)] = (checksums.ROW if fmt == "raw" else checksums.FRAME, w.crcs)
    # The writer refuses NaN/inf; an edit after conversion may not. The stream masks them (fill audit).
    non_finite = {k: int(np.count_nonzero(~np.isfinite(a))) for k, a in (("observation.state", state), ("action", action))}
    names = {k: reader.features[k].names if k in reader.features else None for k in dims}
    return {"cameras": {cam: {"key": key, "source_shape": list(reader.features[key].shape[:2]),
                              "renditions": {str(s): f for s, f in opt.renditions(cam).items()},
                              "stats": {"file": stats_files[cam], "columns": list(frame_stats.COLUMNS),
                                        "source": frame_stats.describe(opt.renditions(cam))}}
                        for cam, key in cams.items()},
            "state_names": names["observation.state"],
            "action_names": names["action"], "frames": frames, "episodes": episodes, "non_finite": non_finite,
            "tables": tables}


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


def _up_to_date(root: Path, opt: layout.CacheOptions, *, verify: bool) -> dict | None:
    """The installed manifest, marked "kept", when the cache is fresh and intact (after repairing
    damaged episodes in place where `verify` found some), None when it must be built."""
    final = layout.cache_dir(root)
    if not (final / layout.MANIFEST).exists():
        return None
    old = json.loads((final / layout.MANIFEST).read_text())
    if old.get("version") != layout.VERSION or old.get("options") != opt.to_json():
        return None
    if freshness.verify(root, final, old["sources"]):
        return None
    problems = damage(root, old)
    if problems:
        print(f"lola-data: warning: {final}: {problems[0]}; rebuilding the whole cache", file=sys.stderr)
        return None
    old = old | {"kept": True}
    if not verify:
        return old
    try:
        repaired = repair(root, old)
    except Unrepairable as exc:
        print(f"lola-data: warning: {final}: {exc}; rebuilding the whole cache", file=sys.stderr)
        return None
    return old | ({"repaired": repaired} if repaired else {})


def build_cache(dataset_root: str | Path, options: layout.CacheOptions | None = None, *, progress: bool = True,
                force: bool = False, verify: bool = False) -> dict:
    """Build (or rebuild when stale or built with other options) one dataset's cache; returns its
    manifest. A fresh cache is kept (the manifest returned says "kept": True); `verify` reads every
    checksum of one and repairs its damaged episodes in place (then listed under "repaired")."""
    root = Path(dataset_root)
    opt = options or layout.CacheOptions()
    _check(opt)
    store, name = root.parent, root.name
    lock_dir = store_layout.staging_dir(store, name)
    lock_dir.mkdir(parents=True, exist_ok=True)
    with FileLock(lock_dir / ".lock"):  # no seal may swap the dataset while its cache is built
        final = layout.cache_dir(root)
        kept = None if force else _up_to_date(root, opt, verify=verify)
        if kept is not None:
            return kept
        for old_tmp in final.parent.glob(".cache-tmp-*"):
            shutil.rmtree(old_tmp)  # an interrupted build
        tmp = final.parent / f".cache-tmp-{time.time_ns()}"
        tmp.mkdir(parents=True)
        t0 = time.perf_counter()
        sources = freshness.identity(root)  # digests every source; the build reads them next
        reader = DatasetReader(root)
        try:
            written = _write(reader, tmp, opt, progress)
        finally:
            reader.close()
        change = freshness.first_change(sources, freshness.stat_identity(root))
        if change:
            raise StoreError(f"{root}: {change} while its cache was being built; run the build again")
        tables = written.pop("tables")
        manifest = {"version": layout.VERSION, "sources": sources, "options": opt.to_json()} | written
        manifest["stats"] = _normalization_stats(root)
        manifest["checksums"] = checksums.describe(tmp, tables)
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
                      *, progress: bool = True, force: bool = False, verify: bool = False) -> dict[str, dict]:
    """Build the cache of every dataset in a store (or the named ones)."""
    s = Store(store)
    available = s.dataset_names()
    for n in names or []:
        if n not in available:
            raise StoreError(f"{s.root}: no dataset {n!r} (has {', '.join(available) or 'none'})")
    return {n: build_cache(s.root / n, options, progress=progress, force=force, verify=verify)
            for n in (names or available)}
