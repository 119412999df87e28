"""Stores whose frames carry their own identity in their pixels, for exact sampler checks.

Camera c of episode e at frame t is one flat colour: red = 8t + 4, green = 20e + 10,
blue = 60c + 30. Flat colours survive AV1, resizing and JPEG to within a few levels (measured:
0 to -3), so a test reads back exactly which (episode, frame, camera) every image came from.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lola_data.cache import build_store_cache
from lola_data.store import DatasetSchema, DatasetWriter, FeatureSet, episode_key

MAX_FRAMES = 31  # red = 8t + 4 must fit in a byte


def indexed_features(cameras: tuple[str, ...], size: int = 48) -> FeatureSet:
    spec = {"observation.state": {"dtype": "float32", "shape": [3], "names": ["x", "y", "gripper_width"]},
            "action": {"dtype": "float32", "shape": [2], "names": ["dx", "dy"]}}
    for cam in cameras:
        spec[f"observation.images.{cam}"] = {"dtype": "video", "shape": [size, size, 3]}
    return FeatureSet.from_dict(spec)


def indexed_episode(cameras: tuple[str, ...], e: int, length: int, size: int = 48) -> tuple[dict, list[str]]:
    assert length <= MAX_FRAMES
    t = np.arange(length, dtype=np.float32)
    cols: dict = {"observation.state": np.stack([t + 100 * e, -t, np.full(length, 0.5 + e)], 1).astype(np.float32),
                  "action": np.stack([1000 * e + t, t * t], 1).astype(np.float32)}
    for c, cam in enumerate(cameras):
        img = np.empty((length, size, size, 3), np.uint8)
        img[..., 0] = (8 * t + 4)[:, None, None]
        img[..., 1] = 20 * e + 10
        img[..., 2] = 60 * CAMERA_IDS[cam] + 30
        cols[f"observation.images.{cam}"] = img
    tasks = [f"reach {e}"] * (length // 2) + [f"grasp {e}"] * (length - length // 2)
    return cols, tasks


CAMERA_IDS = {"primary": 0, "secondary": 1, "wrist": 2, "top": 3}


def write_indexed(store: Path, name: str, lengths: list[int], cameras: tuple[str, ...], fps: int = 10) -> None:
    schema = DatasetSchema(fps=fps, features=indexed_features(cameras), robot_type="indexed")
    with DatasetWriter(store, name, schema) as w:
        for e, n in enumerate(lengths):
            cols, tasks = indexed_episode(cameras, e, n)
            w.add_episode(episode_key(e), cols, tasks)


def decode(img: np.ndarray) -> tuple[int, int, int]:
    """(frame, episode, camera id) of one channel-first image."""
    r, g, b = (float(img[c].mean()) for c in range(3))
    return int(r // 8), int(g // 20), int(b // 60)  # each value sits mid-bin: codecs move it a few levels


def spec_text(datasets: list[dict], **sample) -> str:
    import yaml

    s = {"views": ["primary", "secondary", "wrist"], "history": {"frames": 25, "spacing_s": 0.1}, "action_horizon": 8,
         "state_width": 6, "action_width": 4} | sample
    return yaml.safe_dump({"name": "test", "seed": 3, "batch_size": 12, "sample": s, "datasets": datasets})


def two_dataset_store(root: Path) -> Path:
    """`arm` (3 cameras, 10 fps, one episode shorter than the history) and `duo` (no secondary, 5 fps)."""
    store = root / "store"
    write_indexed(store, "arm", [30, 5, 12, 20], ("primary", "secondary", "wrist"), fps=10)
    write_indexed(store, "duo", [8, 25], ("primary", "wrist"), fps=5)
    build_store_cache(store, progress=False)
    return store


def arm_store(root: Path) -> tuple[Path, Path]:
    """`arm` (cameras primary and wrist, episodes of 12 and 9 frames) with its cache, and `arm.yaml`,
    a spec sampling it on both cameras: the small store the command-line tests run against."""
    store = root / "store"
    write_indexed(store, "arm", [12, 9], ("primary", "wrist"))
    build_store_cache(store, progress=False)
    (root / "arm.yaml").write_text(spec_text([{"name": "arm", "weight": 1}], views=["primary", "wrist"]))
    return store, root / "arm.yaml"
