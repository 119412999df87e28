"""Runs inside the LeRobot 0.6.1 virtual environment (Python 3.12); imports nothing of ours.

    python lerobot_side.py load ROOT OUT.npz DELTAS_JSON   # read a store with LeRobotDataset
    python lerobot_side.py write ROOT OUT.npz              # write a dataset with LeRobot's writer
    python lerobot_side.py convert21 ROOT OUT.npz          # LeRobot's own v2.1 -> v3.0 script, then `load`
    python lerobot_side.py hf_parquet ROOT OUT.npz         # HF `datasets.load_dataset("parquet")` on data/

`load` saves every frame as LeRobot returns it (images as uint8 HWC), the windows and `_is_pad`
masks for the given delta_timestamps, and every warning LeRobot logged while loading.
"""

from __future__ import annotations

import json
import logging
import sys
import warnings

import numpy as np


class _Collect(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record):
        self.messages.append(f"{record.name}: {record.getMessage()}")


def _uint8_hwc(t) -> np.ndarray:
    a = t.numpy()
    return np.clip(np.round(np.moveaxis(a, -3, -1) * 255.0), 0, 255).astype(np.uint8)


def load(root: str, out: str, deltas: str) -> None:
    collect = _Collect()
    logging.getLogger().addHandler(collect)
    logging.getLogger().setLevel(logging.WARNING)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        plain = LeRobotDataset("local/compat", root=root, video_backend="pyav")
        windowed = LeRobotDataset("local/compat", root=root, video_backend="pyav",
                                  delta_timestamps=json.loads(deltas))
        result: dict[str, list] = {}
        for i in range(len(plain)):
            for k, v in plain[i].items():
                if k == "task":
                    result.setdefault("task", []).append(v)
                elif k.startswith("observation.images."):
                    result.setdefault(k, []).append(_uint8_hwc(v))
                else:
                    result.setdefault(k, []).append(v.numpy())
        for i in range(len(windowed)):
            for k, v in windowed[i].items():
                if k in json.loads(deltas) or k.endswith("_is_pad"):
                    is_image = k.startswith("observation.images.") and not k.endswith("_is_pad")
                    value = _uint8_hwc(v) if is_image else v.numpy()
                    result.setdefault("window/" + k, []).append(value)
    messages = collect.messages + [f"warnings: {w.message}" for w in caught]
    arrays = {k: np.stack(v) if k != "task" else np.array(v) for k, v in result.items()}
    np.savez(out, num_frames=len(plain), num_episodes=plain.num_episodes, warnings=np.array(messages, dtype=str),
             **arrays)


def write(root: str, out: str) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = {
        "observation.state": {"dtype": "float32", "shape": (3,), "names": ["a", "b", "c"]},
        "action": {"dtype": "float32", "shape": (2,), "names": ["x", "y"]},
        "observation.images.front": {"dtype": "video", "shape": (48, 64, 3), "names": ["height", "width", "channels"]},
        "observation.images.wrist": {"dtype": "image", "shape": (32, 32, 3), "names": ["height", "width", "channels"]},
    }
    ds = LeRobotDataset.create("local/by_lerobot", fps=10, features=features, root=root, robot_type="test")
    rng = np.random.default_rng(7)
    truth: dict[str, list] = {}
    for ep in range(4):
        for f in range(6 + 2 * ep):
            yy, xx = np.mgrid[0:48, 0:64]
            front = np.stack([128 + 100 * np.sin(xx / 8 + f * 0.4 + ep), 128 + 100 * np.cos(yy / 9),
                              np.full_like(xx, 40 * ep)], axis=-1).astype(np.uint8)
            frame = {"observation.state": rng.random(3, dtype=np.float32), "action": rng.random(2, dtype=np.float32),
                     "observation.images.front": front,
                     "observation.images.wrist": rng.integers(0, 255, (32, 32, 3), dtype=np.uint8),
                     "task": f"task {ep % 3}"}
            ds.add_frame(dict(frame))  # add_frame pops "task" from the dict it is given
            for k, v in frame.items():
                truth.setdefault(k, []).append(v)
            truth.setdefault("episode_index", []).append(ep)
            truth.setdefault("frame_index", []).append(f)
        ds.save_episode()
    ds.finalize()
    np.savez(out, **{k: np.stack(v) if k != "task" else np.array(v) for k, v in truth.items()})


def convert21(root: str, out: str) -> None:
    """Convert a local v2.1 dataset in place with LeRobot's script (no hub), then load it."""
    from lerobot.scripts.convert_dataset_v21_to_v30 import convert_dataset

    convert_dataset("local/v21", root=root, push_to_hub=False)
    load(root, out, "{}")


def hf_parquet(root: str, out: str) -> None:
    """Plain Hugging Face `datasets` on a dataset's frames: feature types and every column."""
    import glob

    import datasets

    files = sorted(glob.glob(f"{root}/data/*/*.parquet"))
    ds = datasets.load_dataset("parquet", data_files=files, split="train", cache_dir=f"{out}.cache")
    types = {k: repr(v) for k, v in ds.features.items()}
    cols: dict[str, np.ndarray] = {}
    for k, v in ds.features.items():
        if isinstance(v, datasets.Image):
            cols[k] = np.stack([np.asarray(img.convert("RGB")) for img in ds[k]])
        else:
            cols[k] = np.asarray(ds[k])
    np.savez(out, types=np.array(json.dumps(types)), **cols)


if __name__ == "__main__":
    {"load": load, "write": write, "convert21": convert21, "hf_parquet": hf_parquet}[sys.argv[1]](*sys.argv[2:])
