"""LeRobot 0.6.1 loads a store converted from simulator recordings: 4 cameras, fps 20, no warnings."""

from __future__ import annotations

import json

import numpy as np

from converters.franka.convert import NAME, FrankaOptions, run_franka
from franka_helpers import record_scripted
from lola_data.store import DatasetReader


def test_lerobot_loads_a_converted_teleop_recording(tmp_path, lerobot):
    logs = tmp_path / "logs"
    logs.mkdir()
    record_scripted(logs / "a.mcap")
    run_franka(logs, tmp_path / "store", FrankaOptions(progress=False))
    root = tmp_path / "store" / NAME
    deltas = {"action": [0.0, 0.05], "observation.images.wrist": [-0.05, 0.0]}
    got = lerobot("load", str(root), str(tmp_path / "lr.npz"), json.dumps(deltas), out=tmp_path / "lr.npz")
    assert got["warnings"].tolist() == []
    r = DatasetReader(root)
    assert int(got["num_frames"]) == r.num_frames and r.fps == 20
    np.testing.assert_array_equal(got["observation.state"], r.frames(0, columns=["observation.state"])["observation.state"])
    for view in ("primary", "secondary", "top", "wrist"):
        assert got[f"observation.images.{view}"].shape == (r.num_frames, 96, 128, 3)
