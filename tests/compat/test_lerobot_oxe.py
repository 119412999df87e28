"""LeRobot 0.6.1 loads the real Bridge sample as converted by `lola-data convert oxe`, with no
warnings, and returns the same actions, states, tasks and frames as our reader."""

from __future__ import annotations

import json

import numpy as np

from converters.oxe.convert import OxeOptions, run_oxe
from helpers import psnr
from lola_data.store import DatasetReader
from oxe_helpers import BRIDGE


def test_lerobot_loads_the_converted_bridge_sample(tmp_path, lerobot):
    run_oxe(BRIDGE, tmp_path, OxeOptions(progress=False))
    root = tmp_path / "bridge_dataset"
    deltas = {"action": [0.0, 0.2, 0.4], "observation.images.primary": [-0.2, 0.0]}
    got = lerobot("load", str(root), str(tmp_path / "lr.npz"), json.dumps(deltas), out=tmp_path / "lr.npz")
    assert got["warnings"].tolist() == []
    r = DatasetReader(root)
    assert int(got["num_episodes"]) == 25 and int(got["num_frames"]) == r.num_frames
    ours = {k: np.concatenate([r.frames(e, columns=[k])[k] for e in range(25)]) for k in ("action", "observation.state")}
    np.testing.assert_array_equal(got["action"], ours["action"])
    np.testing.assert_array_equal(got["observation.state"], ours["observation.state"])
    tasks = [r.tasks[t] for e in range(25) for t in r.frames(e, columns=["task_index"])["task_index"]]
    assert got["task"].tolist() == tasks
    decoded = np.concatenate([r.video_frames(e, "observation.images.primary", np.arange(r.episode(e).length))
                              for e in range(25)])
    assert psnr(got["observation.images.primary"], decoded) > 45
