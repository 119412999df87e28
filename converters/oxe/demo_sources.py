"""Two small RLDS datasets for `lola-data demo`, in the real on-disk format.

Their feature structures follow the published ones of BridgeData V2 (`bridge_dataset`) and
Fractal/RT-1 (`fractal20220817_data`), restricted to the keys the registry reads; the frames
come from the project's synthetic scene renderer. Written by `rlds_writer` (tfds' serializer,
real TFRecord framing, tfds' DatasetInfo), then read back by the converter like any download.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from converters.oxe.rlds_writer import write_rlds
from lola_data import synthetic


def _features(kind: str, size: int):
    import tensorflow_datasets as tfds

    f = tfds.features
    img = f.Image(shape=(size, size, 3), encoding_format="jpeg")
    if kind == "bridge_dataset":
        step = {"action": f.Tensor(shape=(7,), dtype=np.float32), "language_instruction": f.Text(),
                "is_first": np.bool_, "is_last": np.bool_,
                "observation": f.FeaturesDict({"image_0": img, "image_1": img,
                                               "state": f.Tensor(shape=(7,), dtype=np.float32)})}
    else:
        step = {"action": f.FeaturesDict({"world_vector": f.Tensor(shape=(3,), dtype=np.float32),
                                          "rotation_delta": f.Tensor(shape=(3,), dtype=np.float32),
                                          "gripper_closedness_action": f.Tensor(shape=(1,), dtype=np.float32)}),
                "is_first": np.bool_, "is_last": np.bool_,
                "observation": f.FeaturesDict({"image": img, "natural_language_instruction": f.Text(),
                                               "base_pose_tool_reached": f.Tensor(shape=(7,), dtype=np.float32),
                                               "gripper_closed": f.Tensor(shape=(1,), dtype=np.float32)})}
    return f.FeaturesDict({"steps": f.Dataset(f.FeaturesDict(step))})


def _encode(img: np.ndarray) -> bytes:
    import cv2

    return cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 92])[1].tobytes()


def _episode(kind: str, e: int, length: int, size: int, seed: int) -> dict:
    spec = synthetic.SyntheticSpec(cameras=("primary", "secondary"), height=size, width=size)
    cols, task = synthetic.episode(spec, seed + (0 if kind == "bridge_dataset" else 1000), e, length)
    ee = np.cumsum(cols["action"][:, :6], axis=0).astype(np.float32)
    open_ = cols["action"][:, 6]
    steps = []
    for t in range(length):
        obs_img = {"image_0": cols["observation.images.primary"][t], "image_1": cols["observation.images.secondary"][t]}
        base = {"is_first": t == 0, "is_last": t == length - 1}
        if kind == "bridge_dataset":
            steps.append({**base, "action": cols["action"][t], "language_instruction": task,
                          "observation": {"image_0": _encode(obs_img["image_0"]), "image_1": _encode(obs_img["image_1"]),
                                          "state": np.concatenate([ee[t], open_[t:t + 1]]).astype(np.float32)}})
        else:  # Fractal's gripper action is relative: +1 close, -1 open, on the steps where it changes
            change = 0.0 if t == 0 or open_[t] == open_[t - 1] else (-1.0 if open_[t] > 0.5 else 1.0)
            steps.append({**base, "action": {"world_vector": cols["action"][t, :3],
                                             "rotation_delta": cols["action"][t, 3:6],
                                             "gripper_closedness_action": np.array([change], np.float32)},
                          "observation": {"image": _encode(obs_img["image_0"]), "natural_language_instruction": task,
                                          "base_pose_tool_reached": np.concatenate([ee[t, :3], [0, 0, 0, 1]]).astype(np.float32),
                                          "gripper_closed": np.array([1 - open_[t]], np.float32)}})
    return {"steps": steps}


def write_demo_sources(root: Path, episodes: int = 6, length: int = 30, size: int = 128, seed: int = 0) -> Path:
    """root/<name>/<version>/ for bridge_dataset (2 shards) and fractal20220817_data (1 shard)."""
    for kind, version, shards in (("bridge_dataset", "1.0.0", 2), ("fractal20220817_data", "0.1.0", 1)):
        eps = [_episode(kind, e, length, size, seed) for e in range(episodes)]
        per = -(-episodes // shards)
        write_rlds(root, kind, version, _features(kind, size), {"train": [eps[i:i + per] for i in range(0, episodes, per)]})
    return root
