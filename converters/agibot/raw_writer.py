"""Generate small AgiBot World raw releases (h5py + PyAV), for the tests and the demo, in either
proprio layout: the dataset card's (`effector`) or that of a real May 2025 file (`per_arm`).
Values carry their meaning: every h5 column is `base + 0.001 * t` with a base unique to its
(group, column), so a test can tell which source column landed where.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import av
import h5py
import numpy as np

from lola_data import synthetic

SHAPES = {  # h5 key -> per-frame shape (the dataset card's table): the `effector` layout
    "state/joint/position": (14,), "state/effector/position": (2,), "state/end/position": (2, 3),
    "state/end/orientation": (2, 4), "state/head/position": (2,), "state/waist/position": (2,),
    "state/robot/position": (3,), "state/robot/orientation": (4,),
    "action/joint/position": (14,), "action/effector/position": (2,), "action/end/position": (2, 3),
    "action/end/orientation": (2, 4), "action/head/position": (2,), "action/waist/position": (2,),
    "action/robot/velocity": (2,),
}
# the `per_arm` layout of a real May 2025 file: per-arm grippers, extra telemetry, no base velocity
PER_ARM_SHAPES = {
    **{k: v for k, v in SHAPES.items() if "/effector/" not in k and k != "action/robot/velocity"},
    "state/left_effector/position": (1,), "state/right_effector/position": (1,),
    "action/left_effector/position": (1,), "action/right_effector/position": (1,),
    "state/end/wrench": (12,), "state/joint/current_value": (14,),
}
PER_ARM_EMPTY = (  # present in that file with shape (0,)
    "action/joint/effort", "action/joint/velocity", "action/left_effector/force", "action/right_effector/force",
    "action/robot/orientation", "action/robot/position", "state/end/angular", "state/end/velocity",
    *[f"state/{g}/{f}" for g in ("joint", "head", "waist", "left_effector", "right_effector")
      for f in ("effort", "velocity")],
    "state/left_effector/force", "state/right_effector/force",
    "state/robot/orientation_drift", "state/robot/position_drift",
)
PER_ARM_INDEXED = ("action/left_effector", "action/right_effector")  # an index [N]: every frame commanded
ALL_KEYS = sorted(set(SHAPES) | set(PER_ARM_SHAPES))


def column_value(key: str, col: int, t: np.ndarray) -> np.ndarray:
    """The generated value of flattened column `col` of `key` at frames t."""
    if key.startswith("action/") and key.endswith("effector/position"):  # closedness 0..1, closing halfway
        return np.clip((t - t.max() / 2) / 5, 0, 1) if t.size else t
    if key.startswith("state/") and key.endswith("effector/position"):  # opening in mm, closing as commanded
        return 90 - 60 * np.clip((t - t.max() / 2 - 2) / 5, 0, 1) if t.size else t
    return (ALL_KEYS.index(key) + 1) * 10 + col + 0.001 * t


def real_index(n: int, first: int = 24, gaps: int = 41) -> list[int]:
    """Commanded frames shaped like the real file's action/end/index (1,925 of 1,990 frames):
    nothing before `first`, then every frame to the last but `gaps` spread evenly."""
    frames = np.arange(first, n)
    drop = np.linspace(1, len(frames) - 2, gaps).round().astype(int) if gaps else []
    return np.delete(frames, drop).tolist()


@dataclass
class EpisodeSpec:
    episode_id: int
    frames: int
    layout: str = "effector"  # or "per_arm" (PER_ARM_SHAPES, PER_ARM_EMPTY, ns timestamps)
    short_action: dict[str, int] = field(default_factory=dict)  # action group ("action/end") -> commanded frames
    index: dict[str, list[int]] = field(default_factory=dict)  # group -> commanded frames of a full-length array
    long_action: bool = False
    drop_video: str | None = None  # camera whose mp4 is left out
    video_frames: int | None = None  # write this many frames instead of `frames`
    video_codec: str = "libsvtav1"  # as the release ships them; "libx264" for a stream the store cannot copy
    tactile: bool = False
    dexterous: bool = False


def _write_h5(path: Path, spec: EpisodeSpec) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    n = spec.frames
    per_arm = spec.layout == "per_arm"
    with h5py.File(path, "w") as f:
        if per_arm:  # int64 ns at about 29 Hz, jittered as recorded
            steps = 34_400_000 + (np.arange(n) % 7 - 3) * 150_000
            f["timestamp"] = 1_746_600_000_000_000_000 + np.cumsum(steps).astype(np.int64)
            for key in PER_ARM_EMPTY:
                f[key] = np.zeros((0,), np.float32)
            for group in PER_ARM_INDEXED:
                f[f"{group}/index"] = np.arange(n, dtype=np.int64)
        else:
            f["timestamp"] = (np.arange(n) * 16_666_667).astype(np.int64)  # the release's unreliable 60 Hz stamps
        for key, shape in (PER_ARM_SHAPES if per_arm else SHAPES).items():
            if spec.dexterous and key.endswith("effector/position"):
                shape = (12,) if shape == (2,) else (10,)
            cols = int(np.prod(shape))
            rows = n + 3 if spec.long_action and key.startswith("action/joint") else n
            data = np.stack([column_value(key, c, np.arange(rows, dtype=np.float64)) for c in range(cols)], 1)
            data = data.reshape((rows, *shape))
            group = key.rsplit("/", 1)[0]
            if group in spec.short_action:
                index = np.linspace(0, n - 1, spec.short_action[group]).round().astype(np.int64)
                if f"{group}/index" not in f:
                    f[f"{group}/index"] = index
                data = data[index]
            elif group in spec.index:  # full length; rows without a command hold zeros
                index = np.asarray(spec.index[group], dtype=np.int64)
                if f"{group}/index" not in f:
                    f[f"{group}/index"] = index
                data[np.setdiff1d(np.arange(rows), index)] = 0
            f[key] = data.astype(np.float32)


def _write_video(path: Path, frames: np.ndarray, codec: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    options = {"preset": "12", "crf": "35"} if codec == "libsvtav1" else {"preset": "ultrafast"}
    with av.open(str(path), "w") as out:
        s = out.add_stream(codec, rate=30, options=options)
        s.pix_fmt, s.height, s.width = "yuv420p", frames.shape[1], frames.shape[2]
        for img in frames:
            for p in s.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                out.mux(p)
        for p in s.encode():
            out.mux(p)


def write_release(root: Path, tasks: dict[int, list[EpisodeSpec]], size: tuple[int, int] = (96, 128),
                  cameras: tuple[str, ...] = ("head", "hand_left", "hand_right")) -> Path:
    """root/{task_info, observations, proprio_stats, parameters}/... for the given tasks."""
    for d in ("task_info", "observations", "proprio_stats", "parameters"):
        (root / d).mkdir(parents=True, exist_ok=True)
    spec = synthetic.SyntheticSpec(cameras=cameras, height=size[0], width=size[1])
    for task_id, episodes in tasks.items():
        items = []
        for e in episodes:
            n = e.frames
            third = n // 3
            items.append({"episode_id": e.episode_id, "task_name": f"task {task_id}: tidy the table",
                          "init_scene_text": f"a table with {task_id % 5 + 2} objects",
                          "label_info": {"action_config": [
                              {"start_frame": 0, "end_frame": third, "action_text": "pick up the cup", "skill": "Pick"},
                              {"start_frame": third + 2, "end_frame": n, "action_text": "place the cup on the tray",
                               "skill": "Place"}]}})
            _write_h5(root / "proprio_stats" / str(task_id) / str(e.episode_id) / "proprio_stats.h5", e)
            cols, _ = synthetic.episode(spec, task_id, e.episode_id, e.video_frames or n)
            for cam in cameras:
                if cam != e.drop_video:
                    _write_video(root / "observations" / str(task_id) / str(e.episode_id) / "videos" / f"{cam}_color.mp4",
                                 cols[f"observation.images.{cam}"], e.video_codec)
            if e.tactile:
                (root / "observations" / str(task_id) / str(e.episode_id) / "tactile").mkdir(parents=True, exist_ok=True)
            (root / "parameters" / str(task_id) / str(e.episode_id) / "camera").mkdir(parents=True, exist_ok=True)
        (root / "task_info" / f"task_{task_id}.json").write_text(json.dumps(items, indent=1))
    return root
