"""One AgiBot World episode -> the store's columns, with the release's known defects handled.

Proprio (state, action, commanded frames, either gripper layout) is read by `proprio`; this
module adds the videos and the per-frame text. Every skip carries its reason into the report:
- a missing or unreadable video, or a video whose frame count differs from the h5: skipped.
- dexterous-hand (wider effector) and visuo-tactile episodes are not supported: skipped with a
  message naming the task.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import av
import h5py
import numpy as np

from converters.agibot import vectors
from converters.agibot.layout import CAMERAS, EpisodeRef, EpisodeSkip, RawRelease
from converters.agibot.proprio import read_proprio

__all__ = ["EpisodeSkip", "Loaded", "frame_tasks", "load_episode"]


@dataclass
class Loaded:
    columns: dict[str, np.ndarray]
    tasks: list[str]
    meta: dict
    layout: str
    uncommanded: dict[str, int] = field(default_factory=dict)  # action group -> frames without a command
    timestamp_hz: float | None = None
    notes: list[str] = field(default_factory=list)


def _video(path, n: int, where: str) -> np.ndarray:
    if not path.exists():
        raise EpisodeSkip(f"{where}: video {path.name} is missing")
    try:
        with av.open(str(path)) as c:
            frames = [fr.to_ndarray(format="rgb24") for fr in c.decode(video=0)]
    except (av.FFmpegError, OSError, ValueError) as exc:
        raise EpisodeSkip(f"{where}: video {path.name} is unreadable ({exc})") from exc
    if len(frames) != n:
        raise EpisodeSkip(f"{where}: video {path.name} has {len(frames)} frames, proprio_stats.h5 has {n}")
    return np.stack(frames)


def frame_tasks(meta: dict, n: int, notes: list[str]) -> list[str]:
    """Per-frame text: each `label_info.action_config` segment's `action_text` over
    [start_frame, end_frame) (end exclusive); the task name elsewhere."""
    name = str(meta.get("task_name") or "").strip() or "agibot task"
    tasks = [name] * n
    for seg in (meta.get("label_info") or {}).get("action_config") or []:
        start, end = int(seg.get("start_frame", 0)), int(seg.get("end_frame", 0))
        text = str(seg.get("action_text") or "").strip()
        if not text:
            continue
        if start < 0 or end > n or start >= end:
            notes.append(f"segment [{start}, {end}) {text!r} clipped to the {n} frames")
        for t in range(max(0, start), min(n, end)):
            tasks[t] = text
    return tasks


def load_episode(release: RawRelease, ref: EpisodeRef, cameras: tuple[str, ...]) -> Loaded:
    where = f"task {ref.task_id} episode {ref.episode_id}"
    if (release.episode_dir(ref) / "tactile").is_dir():
        raise EpisodeSkip(f"{where}: visuo-tactile episodes (task {ref.task_id}) are not supported; "
                          f"leave task {ref.task_id} out with --tasks")
    path = release.proprio(ref)
    if not path.exists():
        raise EpisodeSkip(f"{where}: {path} is missing")
    try:
        with h5py.File(path, "r") as f:
            p = read_proprio(f, where, ref.task_id)
    except OSError as exc:
        raise EpisodeSkip(f"{where}: {path.name} is unreadable ({exc})") from exc
    n, notes = len(p.state), p.notes
    columns = {"observation.state": p.state, "action": p.action, vectors.COMMANDED: p.commanded}
    for cam in cameras:
        columns[f"observation.images.{CAMERAS[cam]}"] = _video(release.video(ref, cam), n, where)
    meta = {"task_id": ref.task_id, "episode_id": ref.episode_id, "task_name": ref.meta.get("task_name"),
            "init_scene_text": ref.meta.get("init_scene_text"),
            "segments": (ref.meta.get("label_info") or {}).get("action_config") or [],
            "proprio_layout": p.layout, "uncommanded_frames": p.uncommanded, "timestamp_hz": p.timestamp_hz}
    return Loaded(columns, frame_tasks(ref.meta, n, notes), meta, p.layout, p.uncommanded, p.timestamp_hz, notes)
