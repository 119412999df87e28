"""`export --format lerobot-v2.1`: a store dataset as LeRobot v2.1 (+ GR00T's modality.json),
read back by our own v2.1 ingest into the same frames and values."""

from __future__ import annotations

import json

import av
import numpy as np
import pyarrow.parquet as pq

from helpers import FPS, small_features, write_dataset
from converters.lerobot.convert import LeRobotOptions, run_lerobot
from converters.franka.convert import ACTION_NAMES, STATE_NAMES
from lola_data.cli import main
from lola_data.export import export_lerobot_v21
from lola_data.export.modality import slices
from lola_data.store import DatasetReader, DatasetSchema

LENGTHS = [6, 9, 4]


def _store(tmp_path):
    schema = DatasetSchema(fps=FPS, features=small_features(), robot_type="test_arm")
    write_dataset(tmp_path / "store", "ds", schema, LENGTHS)
    return tmp_path / "store" / "ds"


def test_export_writes_the_v21_layout_and_reads_back_equal(tmp_path):
    root = _store(tmp_path)
    out = tmp_path / "v21"
    export_lerobot_v21(root, out)
    info = json.loads((out / "meta/info.json").read_text())
    assert info["codebase_version"] == "v2.1" and info["total_videos"] == len(LENGTHS) and info["total_chunks"] == 1
    assert info["data_path"] == "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
    eps = [json.loads(x) for x in (out / "meta/episodes.jsonl").read_text().splitlines()]
    assert [e["length"] for e in eps] == LENGTHS
    stats = [json.loads(x) for x in (out / "meta/episodes_stats.jsonl").read_text().splitlines()]
    img = np.asarray(stats[0]["stats"]["observation.images.primary"]["std"])
    assert img.shape == (3, 1, 1) and np.all(img > 0)  # image stats kept, never zero-std
    r = DatasetReader(root)
    for e, n in enumerate(LENGTHS):
        table = pq.read_table(out / f"data/chunk-000/episode_{e:06d}.parquet")
        np.testing.assert_array_equal(np.stack(table.column("observation.state").to_numpy(zero_copy_only=False)),
                                      r.frames(e)["observation.state"])
        with av.open(str(out / f"videos/chunk-000/observation.images.primary/episode_{e:06d}.mp4")) as c:
            frames = np.stack([f.to_ndarray(format="rgb24") for f in c.decode(c.streams.video[0])])
            assert c.streams.video[0].start_time in (0, None)
        np.testing.assert_array_equal(frames, r.video_frames(e, "observation.images.primary", np.arange(n)))
    back = run_lerobot(out, tmp_path / "again", LeRobotOptions(name="ds", progress=False, cache=False))
    assert back["datasets"][0]["video"]["observation.images.primary"].startswith("packet copy")
    b = DatasetReader(tmp_path / "again" / "ds")
    assert b.tasks == r.tasks and b.features.check_same(r.features, "roundtrip") is None
    for e, n in enumerate(LENGTHS):
        for key, value in r.frames(e).items():
            np.testing.assert_array_equal(b.frames(e)[key], value, err_msg=key)
        np.testing.assert_array_equal(b.video_frames(e, "observation.images.primary", np.arange(n)),
                                      r.video_frames(e, "observation.images.primary", np.arange(n)))


def test_modality_json_slices_state_and_action_by_names(tmp_path):
    root = _store(tmp_path)
    export_lerobot_v21(root, tmp_path / "v21")
    m = json.loads((tmp_path / "v21/meta/modality.json").read_text())
    assert m["state"] == {"x": {"start": 0, "end": 1, "original_key": "observation.state"},
                          "y": {"start": 1, "end": 2, "original_key": "observation.state"},
                          "gripper_width": {"start": 2, "end": 3, "original_key": "observation.state"}}
    assert m["video"] == {"primary": {"original_key": "observation.images.primary"},
                          "wrist": {"original_key": "observation.images.wrist"}}
    assert m["annotation"] == {"human.task_description": {"original_key": "task_index"}}
    assert slices(STATE_NAMES, 15, "state") == {"joint": {"start": 0, "end": 7}, "gripper_width": {"start": 7, "end": 8},
                                                "ee_pos": {"start": 8, "end": 11}, "ee_quat": {"start": 11, "end": 15}}
    assert list(slices(ACTION_NAMES, 7, "action")) == ["delta_ee_pos", "delta_ee_rot", "gripper_open"]
    assert slices(None, 4, "action") == {"action": {"start": 0, "end": 4}}
    so = ["shoulder_pan.pos", "shoulder_lift.pos", "elbow_flex.pos", "wrist_flex.pos", "wrist_roll.pos", "gripper.pos"]
    assert list(slices(so, 6, "state")) == ["shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll",
                                            "gripper"]


def test_export_refuses_an_existing_folder_in_one_line(tmp_path, capsys):
    root = _store(tmp_path)
    (tmp_path / "taken").mkdir()
    assert main(["export", str(root), "--format", "lerobot-v2.1", "--out", str(tmp_path / "taken")]) == 1
    err = capsys.readouterr().err
    assert err.strip().endswith("already exists (export writes a new folder)") and err.count("\n") == 1
