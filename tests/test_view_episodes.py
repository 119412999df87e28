"""`view STORE/DATASET`, and Rerun's own LeRobot loader as the oracle that our datasets open in
Rerun: one recording per episode with every camera, the state and the action, frame for frame."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from rerun_helpers import entity_rows, recordings, rr, static_values, values
from stream_helpers import CAMERA_IDS, write_indexed

from lola_data.cli import main

LENGTHS = {"arm": [30, 5, 12, 20], "duo": [8, 25]}
CAMERAS = {"arm": ("primary", "secondary", "wrist"), "duo": ("primary", "wrist")}


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("view_episodes") / "store"
    for name, lengths in LENGTHS.items():
        write_indexed(root, name, lengths, CAMERAS[name], fps=10 if name == "arm" else 5)
    return root


@pytest.mark.parametrize("name", sorted(LENGTHS))
def test_rerun_lerobot_loader_opens_a_dataset_as_one_recording_per_episode_with_every_frame(store, name, tmp_path):
    out = tmp_path / "loader.rrd"
    rec = rr.RecordingStream("lerobot-loader-check", recording_id="caller")  # the loader adds its own
    rec.save(out)
    rec.log_file_from_path(store / name)  # Rerun's built-in LeRobot data loader
    rec.flush()
    rec.disconnect()
    lengths = LENGTHS[name]
    assert sorted(recordings(out)) == sorted(["caller"] + [f"episode_{e}" for e in range(len(lengths))])
    for e, n in enumerate(lengths):
        videos = entity_rows(out, "VideoStream:sample", recording=f"episode_{e}")
        assert dict(videos) == {f"/observation.images.{cam}": n for cam in CAMERAS[name]}
        scalars = entity_rows(out, "Scalars:scalars", recording=f"episode_{e}")
        assert dict(scalars) == {"/observation.state": n, "/action": n}


def test_view_of_a_dataset_logs_cameras_named_series_and_task_text_per_episode(store, tmp_path, capsys):
    out = tmp_path / "arm.rrd"
    assert main(["view", str(store / "arm"), "--episodes", "0,3", "--out", str(out)]) == 0
    assert "viewed 2 episodes of arm (50 frames)" in capsys.readouterr().out
    assert recordings(out) == ["arm"]
    images = entity_rows(out, "Image:buffer")
    assert dict(images) == {f"/episode_{e}/observation.images.{cam}": n for e, n in ((0, 30), (3, 20))
                            for cam in CAMERAS["arm"]}
    assert dict(entity_rows(out, "Scalars:scalars")) == {f"/episode_{e}/{k}": n for e, n in ((0, 30), (3, 20))
                                                         for k in ("observation.state", "action")}
    assert static_values(out, "/episode_3/observation.state", "SeriesLines:names") == ["x", "y", "gripper_width"]
    assert static_values(out, "/episode_3/action", "SeriesLines:names") == ["dx", "dy"]
    frames = values(out, "/episode_3/observation.images.wrist", "Image:buffer", "frame_index")
    for t in (0, 7, 19):  # the pixels say which episode, frame and camera they are (stream_helpers)
        img = np.array(frames[t][0], np.uint8).reshape(48, 48, 3)
        r, g, b = (float(img[..., c].mean()) for c in range(3))
        assert (int(r // 8), int(g // 20), int(b // 60)) == (t, 3, CAMERA_IDS["wrist"])
    state = values(out, "/episode_3/observation.state", "Scalars:scalars", "frame_index")
    assert state[7] == [7 + 300, -7, 3.5]  # the episode's own values (stream_helpers.indexed_episode)
    tasks = values(out, "/episode_3/task", "TextLog:text", "frame_index")
    assert tasks == {0: ["reach 3"], 10: ["grasp 3"]}
    provenance = static_values(out, "/episode_3/provenance", "TextDocument:text")[0]
    assert "arm, episode 3" in provenance and "frames: 20 at 10 fps" in provenance


def test_view_without_the_rerun_extra_is_one_line_naming_the_install(store, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "rerun", None)  # what `import rerun` meets where the extra is missing
    assert main(["view", str(store / "arm"), "--out", str(tmp_path / "x.rrd")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'lola-data[view]'" in err and not (tmp_path / "x.rrd").exists()


@pytest.mark.parametrize("argv,message", [
    (["--spec", "SPEC", "--store", "STORE"], "not both"),
    (["--samples", "3"], "--samples belongs to `view --spec"),
])
def test_view_mixing_its_two_forms_is_a_usage_error(store, tmp_path, capsys, argv, message):
    spec = tmp_path / "s.yaml"
    spec.write_text("name: x\n")
    argv = [str(spec) if a == "SPEC" else str(store) if a == "STORE" else a for a in argv]
    assert main(["view", str(store / "arm"), *argv, "--out", str(tmp_path / "x.rrd")]) == 2
    assert message in capsys.readouterr().err


def test_view_of_an_episode_the_dataset_lacks_names_the_range(store, tmp_path, capsys):
    assert main(["view", str(store / "duo"), "--episodes", "2", "--out", str(tmp_path / "x.rrd")]) == 1
    assert "--episodes 2: the dataset has episodes 0..1" in capsys.readouterr().err
