"""One AgiBot World episode -> the store's columns, with the release's known defects handled.

Defects and what happens (every skip carries its reason into the conversion report):
- `action/<group>/*` shorter than the frame count: values are placed at `action/<group>/index`;
  frames between commands hold the last command, frames before the first hold the first
  (a command stays in force until the next one). Noted in the report.
- longer than the frame count, or an index outside the episode: corrupt, skipped.
- a group with no commands at all: skipped, except the base (often empty: zeros, noted).
- a missing or unreadable video, or a video whose frame count differs from the h5: skipped.
- `/timestamp` is ignored (unreliable in the release); time is frame_index / 30.
- dexterous-hand (12-d effector) and visuo-tactile episodes are not supported: skipped with a
  message naming the task.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import av
import h5py
import numpy as np

from converters.agibot import vectors
from converters.agibot.layout import CAMERAS, EpisodeRef, RawRelease
from lola_data.errors import LolaDataError


class EpisodeSkip(LolaDataError):
    """This episode cannot be converted; the message is the reason."""


@dataclass
class Loaded:
    columns: dict[str, np.ndarray]
    tasks: list[str]
    meta: dict
    notes: list[str] = field(default_factory=list)


def _frames(f: h5py.File, where: str) -> int:
    if "state/joint/position" not in f:
        raise EpisodeSkip(f"{where}: no state/joint/position")
    return int(f["state/joint/position"].shape[0])


def _flat(arr: np.ndarray, n: int) -> np.ndarray:
    return np.asarray(arr, dtype=np.float64).reshape(n, -1)


def _state_block(f: h5py.File, key: str, n: int, where: str, notes: list[str]) -> np.ndarray | None:
    if key not in f or f[key].shape[0] == 0:
        if key in vectors.OPTIONAL:
            notes.append(f"{key} is empty: zeros")
            return None
        raise EpisodeSkip(f"{where}: {key} is missing or empty")
    if f[key].shape[0] != n:
        raise EpisodeSkip(f"{where}: {key} has {f[key].shape[0]} rows, the episode has {n} frames")
    return _flat(f[key][()], n)


def _action_block(f: h5py.File, key: str, n: int, where: str, notes: list[str]) -> np.ndarray | None:
    group = key.rsplit("/", 1)[0]
    m = f[key].shape[0] if key in f else 0
    if m == 0:
        if key in vectors.OPTIONAL:
            notes.append(f"{key} is empty: zeros")
            return None
        raise EpisodeSkip(f"{where}: {key} has no commands")
    values = _flat(f[key][()], m)
    if m > n:
        raise EpisodeSkip(f"{where}: {key} has {m} rows, more than the {n} frames (corrupt)")
    if m == n:
        return values
    index_key = f"{group}/index"
    if index_key not in f or f[index_key].shape[0] != m:
        raise EpisodeSkip(f"{where}: {key} has {m} of {n} rows and no matching {index_key}")
    index = np.asarray(f[index_key][()], dtype=np.int64)
    if index.min() < 0 or index.max() >= n or np.any(np.diff(index) <= 0):
        raise EpisodeSkip(f"{where}: {index_key} is not increasing within [0, {n})")
    slot = np.searchsorted(index, np.arange(n), side="right") - 1  # the last command at or before t
    notes.append(f"{key}: {m} of {n} frames commanded, placed by {index_key}; gaps hold the last command")
    return values[np.maximum(slot, 0)]


def _vector(f: h5py.File, layout, n: int, where: str, notes: list[str], action: bool) -> np.ndarray:
    blocks: dict[str, np.ndarray | None] = {}
    out = np.zeros((n, len(layout)), np.float32)
    for i, (key, _name, col) in enumerate(layout):
        if key not in blocks:
            blocks[key] = (_action_block if action else _state_block)(f, key, n, where, notes)
        if blocks[key] is not None:
            value = blocks[key][:, col]
            out[:, i] = 1 - value if key in vectors.INVERTED else value
    return out


def _gripper_check(state: np.ndarray, action: np.ndarray, notes: list[str]) -> None:
    """State opening (mm) and commanded opening should move together where the gripper moves."""
    for arm in vectors.ARMS:
        s = state[:, vectors.STATE_NAMES.index(f"{arm}_gripper_opening_mm")]
        a = action[:, vectors.ACTION_NAMES.index(f"{arm}_gripper_open")]
        if s.std() > 1e-3 and a.std() > 1e-3:
            corr = float(np.corrcoef(s, a)[0, 1])
            if corr < -0.5:
                notes.append(f"{arm} gripper: state opening and commanded opening move in opposite directions "
                             f"(correlation {corr:.2f}); check the release's sign convention")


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
    notes: list[str] = []
    try:
        with h5py.File(path, "r") as f:
            n = _frames(f, where)
            effector = f.get("state/effector/position")
            if effector is not None and effector.ndim == 2 and effector.shape[1] == 12:
                raise EpisodeSkip(f"{where}: dexterous-hand episodes (12-d effector, task {ref.task_id}) are not "
                                  f"supported; leave task {ref.task_id} out with --tasks")
            state = _vector(f, vectors.STATE, n, where, notes, action=False)
            action = _vector(f, vectors.ACTION, n, where, notes, action=True)
    except OSError as exc:
        raise EpisodeSkip(f"{where}: {path.name} is unreadable ({exc})") from exc
    if n == 0:
        raise EpisodeSkip(f"{where}: the episode has no frames")
    _gripper_check(state, action, notes)
    columns = {"observation.state": state, "action": action}
    for cam in cameras:
        columns[f"observation.images.{CAMERAS[cam]}"] = _video(release.video(ref, cam), n, where)
    meta = {"task_id": ref.task_id, "episode_id": ref.episode_id, "task_name": ref.meta.get("task_name"),
            "init_scene_text": ref.meta.get("init_scene_text"),
            "segments": (ref.meta.get("label_info") or {}).get("action_config") or []}
    return Loaded(columns, frame_tasks(ref.meta, n, notes), meta, notes)
