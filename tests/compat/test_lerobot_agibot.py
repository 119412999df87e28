"""LeRobot 0.6.1 loads a converted AgiBot World release (three 30 fps cameras, 40-d state,
36-d action and its bool commanded mask, per-frame sub-task text, both proprio layouts, source
AV1 copied beside a re-encoded h264 source) with no warnings and returns our values."""

from __future__ import annotations

import json

import numpy as np

from converters.agibot.convert import NAME, AgibotOptions, run_agibot
from converters.agibot import vectors
from converters.agibot.raw_writer import EpisodeSpec, real_index, write_release
from lola_data.store import DatasetReader


def test_lerobot_loads_a_converted_agibot_release(tmp_path, lerobot):
    index = real_index(20, first=4, gaps=2)
    raw = write_release(tmp_path / "raw", {327: [EpisodeSpec(1, 20), EpisodeSpec(2, 16, short_action={"action/end": 5},
                                                                   video_codec="libx264"),
                                                 EpisodeSpec(3, 20, layout="per_arm", index={"action/joint": index})]})
    run_agibot(raw, tmp_path / "store", AgibotOptions(progress=False))
    root = tmp_path / "store" / NAME
    deltas = {"action": [0.0, 1 / 30], "observation.images.primary": [-1 / 30, 0.0]}
    got = lerobot("load", str(root), str(tmp_path / "lr.npz"), json.dumps(deltas), out=tmp_path / "lr.npz")
    assert got["warnings"].tolist() == []
    r = DatasetReader(root)
    assert int(got["num_episodes"]) == 3 and int(got["num_frames"]) == 56
    for key in ("observation.state", "action", vectors.COMMANDED):
        np.testing.assert_array_equal(got[key], np.concatenate([r.frames(e, columns=[key])[key] for e in range(3)]))
    assert got[vectors.COMMANDED].dtype == bool and not got[vectors.COMMANDED][36:40].all()
    tasks = [r.tasks[t] for e in range(3) for t in r.frames(e, columns=["task_index"])["task_index"]]
    assert got["task"].tolist() == tasks and "pick up the cup" in tasks
    for view in ("primary", "wrist_left", "wrist_right"):
        assert got[f"observation.images.{view}"].shape == (56, 96, 128, 3)
        ours = np.concatenate([r.video_frames(e, f"observation.images.{view}", list(range(n)))
                               for e, n in enumerate((20, 16, 20))])
        np.testing.assert_array_equal(got[f"observation.images.{view}"], ours)  # copied and re-encoded segments
