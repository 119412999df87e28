"""A LeRobot v2.0 dataset as NVIDIA's GR00T demo sets publish it (`robot_sim.PickNPlace`), with
the properties that set has: `fps: 20.0` (a float), float64 state and action as list columns,
no `frame_index` column, `timestamp` one frame late (row k at (k + 1) / 20 s, so 0.05 .. 20.80 s
for 416 rows) against video frames at k / 20 s, two task columns `annotation.human.*` holding
indices into tasks.jsonl, `next.reward` / `next.done`, `meta/modality.json`, and a declared
camera `observation.images.egoview` with no files at all.

Written with the real writers (pyarrow, PyAV h264). Every frame carries its episode and frame
index as a row of black and white blocks (`read_marks` reads them back), so a test can see
which source frame a stored row shows.
"""

from __future__ import annotations

import json
from pathlib import Path

import av
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lola_data.store import VideoEncoding
from lola_data.store.video import encode_segment

FPS = 20.0
SIZE = (16, 96)  # 12 blocks of 8 px: 9 bits of frame index, 3 of episode
BLOCK = 8
CAMERA, GHOST = "observation.images.ego_view", "observation.images.egoview"
STATE_DIM = 13
TASKS = ["pick the pear from the counter and place it in the plate", "pick the apple and place it in the basket",
         "valid"]
MODALITY = {"state": {"left_arm": {"start": 0, "end": 7}, "left_hand": {"start": 7, "end": 13}},
            "action": {"left_arm": {"start": 0, "end": 7}, "left_hand": {"start": 7, "end": 13}},
            "video": {"ego_view": {"original_key": CAMERA}},
            "annotation": {"human.action.task_description": {}, "human.validity": {}}}


def marked_frames(episode: int, length: int) -> np.ndarray:
    """Frame k: bit b of `k + 512 * episode` as block b, white for 1 and black for 0."""
    h, w = SIZE
    out = np.zeros((length, h, w, 3), np.uint8)
    for k in range(length):
        code = k + 512 * episode
        for b in range(w // BLOCK):
            out[k, :, b * BLOCK:(b + 1) * BLOCK] = 230 if code >> b & 1 else 25
    return out


def read_marks(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(episode, frame index) each decoded frame shows."""
    blocks = frames.reshape(len(frames), SIZE[0], -1, BLOCK, 3).mean(axis=(1, 3, 4)) > 128
    code = (blocks * (1 << np.arange(blocks.shape[1]))).sum(axis=1)
    return code // 512, code % 512


def _info(lengths: list[int], task_ids: list[int]) -> dict:
    video = {"dtype": "video", "shape": [*SIZE, 3], "names": ["height", "width", "channel"],
             "video_info": {"video.fps": FPS, "video.codec": "h264", "video.pix_fmt": "yuv420p",
                            "video.is_depth_map": False, "has_audio": False}}
    vec = {"shape": [STATE_DIM], "names": [f"motor_{i}" for i in range(STATE_DIM)]}
    scalar = lambda dtype: {"dtype": dtype, "shape": [1]}  # noqa: E731
    return {"codebase_version": "v2.0", "robot_type": "GR1ArmsOnly", "total_episodes": len(lengths),
            "total_frames": sum(lengths), "total_tasks": len(task_ids), "total_videos": len(lengths),
            "total_chunks": 1, "chunks_size": 1000, "fps": FPS, "splits": {"train": f"0:{len(lengths)}"},
            "data_path": "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet",
            "video_path": "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4",
            "features": {CAMERA: video, GHOST: json.loads(json.dumps(video)),
                         "observation.state": {"dtype": "float64", **vec}, "action": {"dtype": "float64", **vec},
                         "timestamp": scalar("float64"), "annotation.human.action.task_description": scalar("int64"),
                         "task_index": scalar("int64"), "annotation.human.validity": scalar("int64"),
                         "episode_index": scalar("int64"), "index": scalar("int64"),
                         "next.reward": scalar("float64"), "next.done": scalar("bool")}}


def write_gr00t(root: Path, lengths: list[int], *, task_ids: tuple[int, ...] = (0, 1, 2)) -> dict:
    """Write the dataset; `task_ids`: the tasks.jsonl indices of TASKS (gaps allowed).

    Returns {"info", "episodes": [{key: source values}], "tasks": [[text per frame]],
    "validity": [[text per frame]]}."""
    info = _info(lengths, list(task_ids))
    fps = int(FPS)
    out = {"info": info, "episodes": [], "tasks": [], "validity": []}
    first = 0
    for e, n in enumerate(lengths):
        rng = np.random.default_rng(e)
        state = rng.normal(size=(n, STATE_DIM))  # float64 values no float32 holds exactly
        state[0, 0] = 0.1
        action = rng.normal(size=(n, STATE_DIM)) * 3.0
        task = task_ids[e % 2]
        ts = (np.arange(n) + 1) / FPS  # one frame late, as GR00T's sets
        cols = {"observation.state": pa.array(list(state), pa.list_(pa.float64())),
                "action": pa.array(list(action), pa.list_(pa.float64())),
                "timestamp": pa.array(ts, pa.float64()),
                "annotation.human.action.task_description": pa.array(np.full(n, task), pa.int64()),
                "task_index": pa.array(np.full(n, task), pa.int64()),
                "annotation.human.validity": pa.array(np.full(n, task_ids[2]), pa.int64()),
                "episode_index": pa.array(np.full(n, e), pa.int64()),
                "index": pa.array(np.arange(first, first + n), pa.int64()),
                "next.reward": pa.array(np.r_[np.zeros(n - 1), 1.0], pa.float64()),
                "next.done": pa.array(np.arange(n) == n - 1, pa.bool_())}
        path = root / info["data_path"].format(episode_chunk=0, episode_index=e)
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.table(cols), path)
        video = root / info["video_path"].format(episode_chunk=0, video_key=CAMERA, episode_index=e)
        video.parent.mkdir(parents=True, exist_ok=True)
        encode_segment(marked_frames(e, n), video, fps, VideoEncoding(vcodec="libx264", g=10, crf=18))
        out["episodes"].append({"observation.state": state, "action": action,
                                "next.reward": cols["next.reward"].to_numpy(), "timestamp": ts})
        out["tasks"].append([TASKS[e % 2]] * n)
        out["validity"].append([TASKS[2]] * n)
        first += n
    meta = root / "meta"
    meta.mkdir(parents=True, exist_ok=True)
    (meta / "info.json").write_text(json.dumps(info, indent=4))
    (meta / "episodes.jsonl").write_text("".join(
        json.dumps({"episode_index": e, "tasks": [TASKS[e % 2], TASKS[2]], "length": n}) + "\n"
        for e, n in enumerate(lengths)))
    (meta / "tasks.jsonl").write_text("".join(json.dumps({"task_index": i, "task": t}) + "\n"
                                              for i, t in zip(task_ids, TASKS)))
    (meta / "modality.json").write_text(json.dumps(MODALITY, indent=4))
    return out


def decode(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Every frame of an mp4 and its pts in seconds."""
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        frames = [(f.to_ndarray(format="rgb24"), float(f.pts * s.time_base)) for f in c.decode(s)]
    return np.stack([f for f, _ in frames]), np.array([t for _, t in frames])
