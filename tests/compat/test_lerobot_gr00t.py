"""LeRobot 0.6.1 opens a GR00T-style v2.0 set converted by `convert lerobot` (tests/gr00t_fixtures.py)
and returns, for every row, the source frame our video rule gave it, and our exact values."""

from __future__ import annotations

import numpy as np

from gr00t_fixtures import CAMERA, read_marks, write_gr00t
from converters.lerobot.convert import LeRobotOptions, run_lerobot
from lola_data.store import Store

LENGTHS = [41, 26, 33]


def test_lerobot_loads_the_converted_gr00t_style_set_with_its_frames_and_values(tmp_path, lerobot):
    expected = write_gr00t(tmp_path / "src", LENGTHS)
    store = tmp_path / "store"
    run_lerobot(tmp_path / "src", store, LeRobotOptions(name="pnp", progress=False, cache=False))
    theirs = lerobot("load", str(store / "pnp"), str(tmp_path / "theirs.npz"), "{}", out=tmp_path / "theirs.npz")
    assert theirs["warnings"].tolist() == []
    assert int(theirs["num_frames"]) == sum(LENGTHS) and int(theirs["num_episodes"]) == len(LENGTHS)
    episode, frame = read_marks(theirs[CAMERA])
    np.testing.assert_array_equal(episode, theirs["episode_index"])
    np.testing.assert_array_equal(frame, theirs["frame_index"])  # row k shows source frame k
    np.testing.assert_array_equal(theirs["frame_index"], np.concatenate([np.arange(n) for n in LENGTHS]))
    for key in ("observation.state", "action"):
        want = np.concatenate([e[key] for e in expected["episodes"]]).astype(np.float32)
        np.testing.assert_array_equal(theirs[key], want, err_msg=key)
    r = Store(store).open("pnp")
    texts = [r.tasks[int(t)] for t in np.ravel(theirs["annotation.human.action.task_description"])]
    assert texts == [t for per in expected["tasks"] for t in per]
