"""Staged episodes: the unit of durability.

An episode handed to the writer is encoded once into its own folder under
`STORE/.staging/<name>/episodes/`: `frames.parquet` (every non-video column plus the per-frame
task text), one `<video_key>.mp4` per camera, `stats.json`, and `manifest.json`. It is built
under a temporary name and renamed into place in one step, so a staged episode is either
complete or absent whatever instant the process dies. Sealing (see `seal.py`) later moves
staged episodes into the LeRobot part. Any number of processes may stage into one dataset.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import uuid
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lola_data.errors import StoreError
from lola_data.lazy_module import lazy_module
from lola_data.store import layout
from lola_data.store import stats as st
from lola_data.store.atomic import fsync_dir, fsync_tree, remove_tree
from lola_data.store.crash_points import crash_point
from lola_data.store.features import FeatureSet
from lola_data.store.video import VideoEncoding, copy_segment, encode_segment
from lola_data.store.video_copy import sample_frames

av = lazy_module("av")  # loaded when a video is first opened: mix and train never open one

MANIFEST = "manifest.json"
FRAMES = "frames.parquet"
STATS = "stats.json"


def episode_dir_name(key: str) -> str:
    return "ep-" + hashlib.sha1(key.encode()).hexdigest()[:20]


@dataclass(frozen=True)
class StagedEpisode:
    path: Path
    key: str
    length: int
    tasks: list[str]  # unique per-frame task strings, in order of first appearance
    nbytes: dict[str, int]  # "data" and each video key -> bytes on disk

    @classmethod
    def load(cls, path: Path) -> "StagedEpisode":
        m = json.loads((path / MANIFEST).read_text())
        return cls(path, m["key"], m["length"], m["tasks"], m["nbytes"])

    def video(self, key: str) -> Path:
        return self.path / f"{key}.mp4"

    def frames(self) -> pa.Table:
        return pq.read_table(self.path / FRAMES)

    def stats(self) -> dict[str, st.Stats]:
        return st.from_json(json.loads((self.path / STATS).read_text()))


def _png(img: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 1])
    assert ok
    return buf.tobytes()


def _frames_table(features: FeatureSet, columns: dict[str, np.ndarray], tasks: list[str], fps: int,
                  pool: ThreadPoolExecutor) -> pa.Table:
    length = len(tasks)
    arrays, fields = [], []
    for f in features.user:
        if f.is_video:
            continue
        col = columns[f.key]
        typ = features.arrow_type(f)
        if f.dtype == "image":
            pngs = list(pool.map(_png, col))
            names = [f"frame-{i:06d}.png" for i in range(length)]
            arr = pa.StructArray.from_arrays([pa.array(pngs, pa.binary()), pa.array(names, pa.string())],
                                             fields=list(typ))
        elif f.dtype == "string":
            arr = pa.array([str(v) for v in col], pa.string())
        elif f.shape == (1,):
            arr = pa.array(col, typ)
        else:
            flat = pa.array(np.ascontiguousarray(col).reshape(-1), typ.value_type)
            arr = pa.FixedSizeListArray.from_arrays(flat, type=typ)
        arrays.append(arr)
        fields.append(pa.field(f.key, typ))
    frame_index = np.arange(length, dtype=np.int64)
    arrays += [pa.array((frame_index / fps).astype(np.float32)), pa.array(frame_index), pa.array(tasks, pa.string())]
    fields += [pa.field("timestamp", pa.float32()), pa.field("frame_index", pa.int64()), pa.field("task", pa.string())]
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields))


def episode_stats(features: FeatureSet, columns: dict[str, np.ndarray], length: int, fps: int,
                  segments: dict[str, Path] | None = None) -> dict[str, st.Stats]:
    """Stats of every feature; a camera given as an encoded segment is checked and sampled from it."""
    out: dict[str, st.Stats] = {}
    for f in features.user:
        if f.dtype == "string":
            continue
        if segments and f.key in segments:
            sampled = sample_frames(segments[f.key], length, fps, f.shape[:2], st.sample_indices(length))
            out[f.key] = st.sampled_image_stats(sampled)
        else:
            out[f.key] = st.image_stats(columns[f.key]) if f.is_visual else st.vector_stats(columns[f.key])
    frame_index = np.arange(length)
    out["timestamp"] = st.vector_stats((frame_index / fps).astype(np.float32))
    out["frame_index"] = st.vector_stats(frame_index)
    return out


def stage_episode(root: Path, key: str, features: FeatureSet, columns: dict[str, np.ndarray], tasks: list[str],
                  fps: int, encoding: VideoEncoding, pool: ThreadPoolExecutor,
                  segments: dict[str, Path] | None = None) -> StagedEpisode | None:
    """Write one validated episode under `root/episodes/`; None if that key is already staged.

    `segments` gives, per video key, an mp4 that already holds the episode's frames (packets
    copied from a source, accepted by `video.copy_refusal` or written 0-based by `video_copy`); it
    is remuxed in at frame k = k / fps instead of encoding frames. Where `columns` has that
    camera's frames they give its stats; otherwise the copied file is checked (frame count, size,
    timing) and the frames the stats sample are decoded from it.
    """
    episodes = root / "episodes"
    final = episodes / episode_dir_name(key)
    if final.exists():
        return None
    tmp = episodes / f".tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir(parents=True)
    try:
        given = segments or {}
        videos = [pool.submit(copy_segment, given[k], tmp / f"{k}.mp4", fps) if k in given else
                  pool.submit(encode_segment, columns[k], tmp / f"{k}.mp4", fps, encoding) for k in features.video_keys]
        sampled = {k: tmp / f"{k}.mp4" for k in given if k not in columns}  # stats from the copied file
        if sampled:
            for job in videos:
                job.result()
        stats_job = pool.submit(episode_stats, features, columns, len(tasks), fps, sampled)
        pq.write_table(_frames_table(features, columns, tasks, fps, pool), tmp / FRAMES)
        for job in videos:
            job.result()
        (tmp / STATS).write_text(json.dumps(st.to_json(stats_job.result())))
        nbytes = {"data": (tmp / FRAMES).stat().st_size}
        nbytes.update({k: (tmp / f"{k}.mp4").stat().st_size for k in features.video_keys})
        manifest = {"key": key, "length": len(tasks), "tasks": list(dict.fromkeys(tasks)), "nbytes": nbytes}
        (tmp / MANIFEST).write_text(json.dumps(manifest))
        fsync_tree(tmp)
        try:
            os.rename(tmp, final)  # the commit point of this episode
            crash_point("stage.committed")
        except OSError:
            shutil.rmtree(tmp)  # another process staged the same key first
            return None
        fsync_dir(episodes)
    except (av.FFmpegError, OSError, ValueError) as exc:  # encoder or disk, not the frames (checked before)
        shutil.rmtree(tmp, ignore_errors=True)
        raise StoreError(f"{episodes}: episode {key!r} could not be staged ({exc})") from exc
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return StagedEpisode(final, key, manifest["length"], manifest["tasks"], nbytes)


def scratch_dir(store: Path, name: str) -> tempfile.TemporaryDirectory:
    """A temporary folder among the staged episodes, named like a writer's temporaries, so that one
    a killed process leaves behind is deleted by the next seal (`remove_dead_temporaries`)."""
    episodes = layout.staging_dir(store, name) / "episodes"
    episodes.mkdir(parents=True, exist_ok=True)
    return tempfile.TemporaryDirectory(prefix=f".tmp-{os.getpid()}-scratch", dir=episodes)


def list_staged(root: Path, *, clear_incomplete: bool = False) -> list[StagedEpisode]:
    """Committed staged episodes, sorted by key (temporary folders of live or dead writers skipped).

    A staged folder is renamed into place complete, so one without its manifest is being removed
    by a seal right now, or was half-deleted by a version that removed file by file. Such folders
    are skipped; under the seal lock (`clear_incomplete`) they are removed.
    """
    episodes = root / "episodes"
    if not episodes.is_dir():
        return []
    found = []
    for p in episodes.iterdir():
        if not p.name.startswith("ep-"):
            continue
        try:
            found.append(StagedEpisode.load(p))
        except FileNotFoundError:
            if clear_incomplete:
                remove_tree(p)
    return sorted(found, key=lambda e: e.key)


def remove_dead_temporaries(root: Path) -> None:
    """Delete temporary folders whose writer process is gone (called under the seal lock)."""
    episodes = root / "episodes"
    if not episodes.is_dir():
        return
    for p in episodes.iterdir():
        if p.name.startswith(".tmp-"):
            pid = int(p.name.split("-")[1])
            if not _alive(pid):
                shutil.rmtree(p, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
