"""A store dataset's frames load with plain Hugging Face `datasets` (the LeRobot venv's 4.x):
`load_dataset("parquet", data_files=...)` keeps every feature's type, images included."""

from __future__ import annotations

import json

import numpy as np

from helpers import FPS, small_features, write_dataset
from lola_data.store import DatasetReader, DatasetSchema

LENGTHS = [5, 7, 4]


def test_frames_load_with_hf_datasets_keeping_feature_types(tmp_path, lerobot):
    schema = DatasetSchema(fps=FPS, features=small_features(video=True, image=True), robot_type="test_arm",
                           data_file_mb=0.002)  # several data files
    write_dataset(tmp_path, "ds", schema, LENGTHS)
    root = tmp_path / "ds"
    assert len(list(root.glob("data/*/*.parquet"))) > 1
    got = lerobot("hf_parquet", str(root), str(tmp_path / "hf.npz"), out=tmp_path / "hf.npz")
    types = json.loads(str(got["types"]))
    assert types["observation.state"].startswith("List(Value('float32'), length=3")
    assert types["action"].startswith("List(Value('float32'), length=2")
    assert types["observation.reward"] == "Value('float32')"
    assert types["observation.images.wrist"].startswith("Image(")
    for key in ("timestamp",):
        assert types[key] == "Value('float32')"
    for key in ("frame_index", "episode_index", "index", "task_index"):
        assert types[key] == "Value('int64')"
    assert "observation.images.primary" not in types  # video frames live in the mp4s

    r = DatasetReader(root)
    ours = {k: np.concatenate([r.frames(e)[k] for e in range(len(LENGTHS))]) for k in got if k != "types"}
    for key, want in ours.items():
        np.testing.assert_array_equal(got[key], want, err_msg=key)
