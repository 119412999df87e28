"""Bad input to the writer: one clear error naming episode, frame and feature; the store untouched."""

from __future__ import annotations

import hashlib
from dataclasses import replace

import numpy as np
import pytest

from helpers import small_episode, write_dataset
from lola_data.errors import FrameError, StoreError
from lola_data.store import DatasetWriter, VideoEncoding, validate_dataset


def _digest(root):
    return {p.relative_to(root): hashlib.sha1(p.read_bytes()).hexdigest() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture
def store_with_two(tmp_path, schema):
    write_dataset(tmp_path, "ds", schema, [5, 6])
    return tmp_path


def _bad(schema, mutate):
    cols, tasks = small_episode(schema.features, 0, 9, 8)
    mutate(cols)
    return cols, tasks


CASES = {
    "wrong shape": (lambda c: c.__setitem__("action", c["action"][:, :1]), "'action': expected shape \\[2\\]"),
    "wrong dtype": (lambda c: c.__setitem__("observation.state", c["observation.state"].astype(np.float64)),
                    "'observation.state': expected dtype float32, got float64"),
    "nan in state": (lambda c: c["observation.state"].__setitem__((5, 1), np.nan),
                     "frame 5, feature 'observation.state': contains NaN"),
    "image dtype": (lambda c: c.__setitem__("observation.images.primary", c["observation.images.primary"].astype(np.float32)),
                    "'observation.images.primary': expected uint8"),
    "unknown feature": (lambda c: c.__setitem__("observation.images.top", c["observation.images.primary"]),
                        "'observation.images.top': unknown feature"),
    "missing camera": (lambda c: c.pop("observation.images.primary"), "'observation.images.primary': missing"),
    "short column": (lambda c: c.__setitem__("action", c["action"][:6]), "'action': has 6 frames, other features have 8"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_columns_raise_one_clear_error(store_with_two, schema, case):
    mutate, message = CASES[case]
    before = _digest(store_with_two / "ds")
    cols, tasks = _bad(schema, mutate)
    with DatasetWriter(store_with_two, "ds", schema) as w:
        with pytest.raises(FrameError, match=message) as err:
            w.add_episode("bad-episode", cols, tasks)
    assert "episode 'bad-episode'" in str(err.value) and "\n" not in str(err.value)
    assert _digest(store_with_two / "ds") == before
    assert validate_dataset(store_with_two / "ds")["episodes"] == 2


def test_frame_missing_a_camera_names_the_frame(store_with_two, schema):
    cols, tasks = small_episode(schema.features, 0, 9, 6)
    frames = [{k: v[i] for k, v in cols.items()} | {"task": tasks[i]} for i in range(6)]
    del frames[4]["observation.images.primary"]
    with DatasetWriter(store_with_two, "ds", schema) as w:
        with pytest.raises(FrameError, match="episode 'e', frame 4, feature 'observation.images.primary': missing"):
            w.add_episode("e", frames=frames)
        frames[4]["observation.images.primary"] = cols["observation.images.primary"][4]
        frames[2]["gripper_force"] = np.float32(1.0)
        with pytest.raises(FrameError, match="frame 2, feature 'gripper_force': unknown feature"):
            w.add_episode("e", frames=frames)
        del frames[2]["gripper_force"]
        assert w.add_episode("e", frames=frames)  # the repaired episode goes in
    assert validate_dataset(store_with_two / "ds")["episodes"] == 3


def test_empty_episode_and_missing_task(store_with_two, schema):
    cols, _ = small_episode(schema.features, 0, 9, 4)
    with DatasetWriter(store_with_two, "ds", schema) as w:
        with pytest.raises(FrameError, match="no frames"):
            w.add_episode("empty", {k: v[:0] for k, v in cols.items()}, [])
        with pytest.raises(FrameError, match="frame 2, feature 'task'"):
            w.add_episode("notask", cols, ["a", "b", "", "d"])


def test_encoder_failure_is_one_line_and_leaves_nothing_staged(tmp_path, schema):
    broken = replace(schema, video=VideoEncoding(pix_fmt="no_such_format"))
    cols, tasks = small_episode(schema.features, 0, 0, 4)
    w = DatasetWriter(tmp_path, "ds", broken)
    with pytest.raises(StoreError, match="episode 'e0' could not be staged") as err:
        w.add_episode("e0", cols, tasks)
    assert "\n" not in str(err.value)
    assert list((tmp_path / ".staging/ds/episodes").iterdir()) == []
    w.close()
    assert not (tmp_path / "ds").exists()
