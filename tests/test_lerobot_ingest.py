"""`convert lerobot`: LeRobot v2.0 / v2.1 / v3.0 datasets, generated from real info.json
structures, become store datasets holding the same frames, values and tasks."""

from __future__ import annotations

import json
import random
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import av
import numpy as np
import pytest

from helpers import FPS, psnr, small_features, write_dataset
from lerobot_fixtures import TASKS, write_lerobot
from converters.lerobot.convert import LeRobotOptions, run_lerobot
from converters.ray_pool import KILL_ONCE_ENV
from lola_data.cli import main
from lola_data.errors import StoreError
from lola_data.store import DatasetSchema, DatasetWriter, Store, VideoEncoding, episode_key, validate_dataset
from lola_data.store.video import encode_segment

LENGTHS = [8, 6, 7]
STRUCTURES = {
    "v2.0_physical-intelligence_libero.json": {"observation.images.primary": "image",
                                               "observation.images.wrist": "wrist_image"},
    "v2.0_aloha_realman.json": {"observation.images.top": "observation.images.cam_high",
                                "observation.images.secondary": "observation.images.cam_low",
                                "observation.images.wrist_left": "observation.images.cam_left_wrist",
                                "observation.images.wrist_right": "observation.images.cam_right_wrist"},
    "v2.1_piper-pi05.json": {"observation.images.primary": "image", "observation.images.wrist": "wrist_image"},
    "v2.1_so101-round4.json": {"observation.images.primary": "observation.images.global",
                               "observation.images.wrist": "observation.images.wrist"},
    "v2.1_unitree-g1.json": {"observation.images.top": "observation.images.cam_high"},
    "v3.0_so100-follower.json": {"observation.images.primary": "observation.images.front"},
}
STATE_KEY = {"v2.0_physical-intelligence_libero.json": ("state", "actions"), "v2.1_piper-pi05.json": ("state", "actions")}


def _convert(tmp_path: Path, structure: str, **kw) -> tuple[dict, dict, Path]:
    src = tmp_path / "src" / structure.removesuffix(".json")
    expected = write_lerobot(src, structure, LENGTHS, defects=kw.pop("defects", None), bframes=kw.pop("bframes", False))
    report = run_lerobot(src, tmp_path / "store", LeRobotOptions(progress=False, cache=False, **kw))
    return expected, report["datasets"][0], tmp_path / "store" / report["datasets"][0]["name"]


def _source_episodes(root: Path) -> list[int]:
    lines = (root / "lola" / "lerobot_episodes.jsonl").read_text().splitlines()
    return [json.loads(x)["source_episode_index"] for x in lines]


def _decode_file(path: Path) -> np.ndarray:
    with av.open(str(path)) as c:
        return np.stack([f.to_ndarray(format="rgb24") for f in c.decode(c.streams.video[0])])


def _source_video(src: Path, info: dict, key: str, episode: int) -> np.ndarray:
    if info["codebase_version"] == "v3.0":
        frames = _decode_file(src / info["video_path"].format(video_key=key, chunk_index=0, file_index=0))
        start = sum(LENGTHS[:episode])
        return frames[start:start + LENGTHS[episode]]
    return _decode_file(src / info["video_path"].format(episode_chunk=0, video_key=key, episode_index=episode))


@pytest.mark.parametrize("structure", list(STRUCTURES))
def test_every_version_converts_with_same_frames_values_and_tasks(tmp_path, structure):
    expected, rep, root = _convert(tmp_path, structure)
    assert validate_dataset(root)["episodes"] == len(LENGTHS)
    assert rep["skipped"] == []
    r = Store(root.parent).open(root.name)
    assert r.fps == int(expected["info"]["fps"]) and r.tasks == TASKS
    state_src, action_src = STATE_KEY.get(structure, ("observation.state", "action"))
    cameras = STRUCTURES[structure]
    assert {k for k in r.features.video_keys + r.features.image_keys} == set(cameras)
    src = tmp_path / "src" / structure.removesuffix(".json")
    for e, values in enumerate(expected["episodes"]):
        got = r.frames(e)
        np.testing.assert_array_equal(got["observation.state"], values[state_src])
        np.testing.assert_array_equal(got["action"], values[action_src])
        assert [r.tasks[t] for t in got["task_index"]] == expected["tasks"][e]
        for canonical, source_key in cameras.items():
            if r.features[canonical].dtype == "image":
                np.testing.assert_array_equal(got[canonical], values[source_key])  # PNG: lossless
            else:  # packet copy: the very bitstream, so the very decoded frames
                ours = r.video_frames(e, canonical, np.arange(LENGTHS[e]))
                np.testing.assert_array_equal(ours, _source_video(src, expected["info"], source_key, e))
    for extra in ("observation.velocity", "observation.effort"):
        if extra in expected["episodes"][0]:
            np.testing.assert_array_equal(r.frames(1)[extra], expected["episodes"][1][extra])
    source = json.loads((root / "lola" / "source.json").read_text())
    assert source["codebase_version"] == expected["info"]["codebase_version"]
    assert {s: v["view"] for s, v in source["views"].items()} == {s: c.rsplit(".", 1)[1] for c, s in cameras.items()}


def test_names_are_normalized_or_generated_on_the_record(tmp_path):
    _, rep, root = _convert(tmp_path, "v2.0_aloha_realman.json")
    r = Store(root.parent).open(root.name)
    assert r.features["observation.state"].names[:2] == ["right_waist", "right_shoulder"]  # [[...]] flattened
    assert len(r.features["observation.effort"].names) == 14
    assert rep["generated_names"] == {}
    _, rep, root = _convert(tmp_path / "libero", "v2.0_physical-intelligence_libero.json")
    r = Store(root.parent).open(root.name)
    assert r.features["observation.state"].names == [f"state_{i}" for i in range(8)]  # ["state"] is not 8 names
    assert r.features["action"].names == [f"action_{i}" for i in range(7)]
    assert rep["generated_names"] == {"state": "state_0..state_7", "actions": "action_0..action_6"}


def test_features_the_store_cannot_hold_are_dropped_on_the_record(tmp_path):
    src = tmp_path / "src" / "so101"
    write_lerobot(src, "v2.1_so101-round4.json", LENGTHS)
    info = json.loads((src / "meta/info.json").read_text())
    info["features"]["language_events"] = {"dtype": "language", "shape": [1], "names": None}  # not in the rows
    info["features"]["observation.depth_grid"] = {"dtype": "float32", "shape": [2, 3], "names": None}
    (src / "meta/info.json").write_text(json.dumps(info))
    rep = run_lerobot(src, tmp_path / "store", LeRobotOptions(progress=False, cache=False))["datasets"][0]
    assert set(rep["dropped"]) == {"language_events", "observation.depth_grid"}
    assert "dtype 'language'" in rep["dropped"]["language_events"] and rep["episodes"] == len(LENGTHS)


def test_defects_are_skipped_with_reasons_and_the_rest_converted(tmp_path):
    for defect, episode, words in [("gap", 1, "a gap of"), ("backwards", 2, "do not increase"),
                                   ("missing_video", 0, "is missing"), ("short_video", 2, "no frame within"),
                                   ("corrupt_video", 0, "cannot open video"),
                                   ("nan", 1, "NaN")]:
        _, rep, root = _convert(tmp_path / defect, "v2.1_so101-round4.json", defects={defect: episode}, skip_bad=True)
        assert [s["key"] for s in rep["skipped"]] == [f"{episode:012d}"], defect
        assert words in rep["skipped"][0]["reason"] and f"episode {episode}" in rep["skipped"][0]["reason"]
        assert validate_dataset(root)["episodes"] == len(LENGTHS) - 1
        assert _source_episodes(root) == [e for e in range(len(LENGTHS)) if e != episode]
    _, rep, _ = _convert(tmp_path / "boundary", "v3.0_so100-follower.json", defects={"boundary": 1}, skip_bad=True)
    assert [s["key"] for s in rep["skipped"]] == [f"{1:012d}"]
    assert "LeRobot would load other rows" in rep["skipped"][0]["reason"]


def test_bframe_streams_are_reencoded_and_the_report_says_so(tmp_path):
    expected, rep, root = _convert(tmp_path, "v2.1_unitree-g1.json", bframes=True)
    assert rep["video"]["observation.images.top"].startswith("re-encoded (the stream reorders frames")
    r = Store(root.parent).open(root.name)
    for e in range(len(LENGTHS)):
        ours = r.video_frames(e, "observation.images.top", np.arange(LENGTHS[e]))
        assert psnr(ours, expected["episodes"][e]["observation.images.cam_high"]) > 30


def test_views_file_renames_and_drops_cameras_on_the_record(tmp_path):
    views = tmp_path / "views.yaml"
    views.write_text("global: secondary\nobservation.images.wrist: null\n")
    _, rep, root = _convert(tmp_path, "v2.1_so101-round4.json", views=views)
    r = Store(root.parent).open(root.name)
    assert r.features.video_keys == ["observation.images.secondary"]
    assert rep["dropped"] == {"observation.images.wrist": "camera dropped by the --views file"}
    assert rep["views"]["observation.images.global"] == {"view": "secondary", "why": "override"}


def test_rerun_resumes_and_adds_only_missing_episodes(tmp_path):
    src = tmp_path / "src" / "so101"
    write_lerobot(src, "v2.1_so101-round4.json", LENGTHS)
    store = tmp_path / "store"
    run_lerobot(src, store, LeRobotOptions(progress=False, cache=False, episodes=[0, 2]))
    rep = run_lerobot(src, store, LeRobotOptions(progress=False, cache=False))
    assert rep["datasets"][0]["episodes"] == 1  # only episode 1 was new
    r = Store(store).open("so101")
    assert r.num_episodes == 3 and sorted(_source_episodes(store / "so101")) == [0, 1, 2]


def test_cli_errors_are_one_line(tmp_path, capsys):
    assert main(["convert", "lerobot", str(tmp_path), "--out", str(tmp_path / "store")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no LeRobot dataset here" in err
    bad = tmp_path / "old"
    (bad / "meta").mkdir(parents=True)
    (bad / "meta" / "info.json").write_text(json.dumps({"codebase_version": "v1.6", "fps": 10, "features": {}}))
    assert main(["convert", "lerobot", str(bad), "--out", str(tmp_path / "store")]) == 1
    err = capsys.readouterr().err
    assert "codebase_version 'v1.6'" in err and err.count("\n") == 1
    src = tmp_path / "store" / "so101"
    write_lerobot(src, "v2.1_so101-round4.json", LENGTHS)
    assert main(["convert", "lerobot", str(src), "--out", str(tmp_path / "store")]) == 1
    assert "would be converted into itself" in capsys.readouterr().err
    assert main(["convert", "lerobot", str(src), "--out", str(tmp_path / "out"), "--episodes", "1,7"]) == 1
    assert "no episode 7 (it has 3)" in capsys.readouterr().err
    assert main(["convert", "lerobot", str(src), "--out", str(tmp_path / "out"), "--episodes", "2", "--no-cache"]) == 0
    assert Store(tmp_path / "out").open("so101").num_episodes == 1
    for version in ("v2.1_so101-round4.json", "v3.0_so100-follower.json"):  # a template missing from info.json
        nopath = tmp_path / "nopath" / version[:4]
        write_lerobot(nopath, version, LENGTHS)
        info = json.loads((nopath / "meta/info.json").read_text())
        del info["video_path"]
        (nopath / "meta/info.json").write_text(json.dumps(info))
        assert main(["convert", "lerobot", str(nopath), "--out", str(tmp_path / "out2")]) == 1
        last = capsys.readouterr().err.strip().splitlines()[-1]  # after the progress bar
        assert last.startswith("lola-data: error: ") and "info.json: video features (" in last, last
        assert last.endswith("but no video_path")


def test_many_datasets_on_ray_survive_a_killed_worker_and_match_in_process(tmp_path, monkeypatch):
    src = tmp_path / "hub"
    write_lerobot(src / "lab" / "so101", "v2.1_so101-round4.json", LENGTHS)
    write_lerobot(src / "lab" / "so100", "v3.0_so100-follower.json", LENGTHS)
    local = run_lerobot(src, tmp_path / "local", LeRobotOptions(progress=False, cache=False))
    marker = tmp_path / "killed"
    monkeypatch.setenv(KILL_ONCE_ENV, str(marker))
    report = run_lerobot(src, tmp_path / "ray", LeRobotOptions(progress=False, cache=False, ray=True, workers=2))
    assert marker.exists()  # a worker really died after staging an episode
    assert [d["name"] for d in report["datasets"]] == [d["name"] for d in local["datasets"]] == ["so100", "so101"]
    for name in ("so100", "so101"):
        a, b = Store(tmp_path / "ray").open(name), Store(tmp_path / "local").open(name)
        assert validate_dataset(a.root)["episodes"] == len(LENGTHS)
        for e, n in enumerate(LENGTHS):
            for key, value in b.frames(e).items():
                np.testing.assert_array_equal(a.frames(e)[key], value, err_msg=key)
            for key in b.features.video_keys:
                np.testing.assert_array_equal(a.video_frames(e, key, np.arange(n)), b.video_frames(e, key, np.arange(n)))


def test_v30_with_many_files_and_chunks_converts_equal(tmp_path):
    schema = replace(DatasetSchema(fps=FPS, features=small_features(), robot_type="arm"), data_file_mb=0.003,
                     video_file_mb=0.01, chunks_size=2)
    write_dataset(tmp_path / "a", "many", schema, [6, 9, 4, 8, 7])
    src = tmp_path / "a" / "many"
    assert len(list(src.glob("videos/*/*/*.mp4"))) >= 3 and len(list(src.glob("data/*"))) >= 2
    rep = run_lerobot(src, tmp_path / "b", LeRobotOptions(progress=False, cache=False))
    assert rep["datasets"][0]["video"]["observation.images.primary"].startswith("packet copy")
    a, b = Store(tmp_path / "a").open("many"), Store(tmp_path / "b").open("many")
    assert a.tasks == b.tasks
    for e in range(a.num_episodes):
        for key, value in a.frames(e).items():
            np.testing.assert_array_equal(b.frames(e)[key], value, err_msg=key)
        n = a.episode(e).length
        np.testing.assert_array_equal(b.video_frames(e, "observation.images.primary", np.arange(n)),
                                      a.video_frames(e, "observation.images.primary", np.arange(n)))


def _convert_proc(src: Path, store: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "lola_data.cli", "convert", "lerobot", str(src), "--out", str(store),
                             "--no-cache"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def test_sigkill_mid_conversion_then_rerun_gives_the_clean_result(tmp_path):
    src = tmp_path / "src" / "so101"
    lengths = [12, 9, 11, 10, 8, 12]
    write_lerobot(src, "v2.1_so101-round4.json", lengths, size=(48, 64))
    clean = tmp_path / "clean"
    t0 = time.perf_counter()
    assert _convert_proc(src, clean).wait(timeout=120) == 0
    duration = time.perf_counter() - t0
    rng = random.Random(3)
    for trial in range(2):
        store = tmp_path / f"t{trial}"
        proc = _convert_proc(src, store)
        time.sleep(rng.uniform(0.5, duration))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        if (store / "so101" / "meta" / "info.json").exists():
            assert validate_dataset(store / "so101")["episodes"] <= len(lengths)
        assert _convert_proc(src, store).wait(timeout=120) == 0
        a, b = Store(store).open("so101"), Store(clean).open("so101")
        assert a.num_episodes == len(lengths)
        for e, n in enumerate(lengths):
            for key, value in b.frames(e).items():
                np.testing.assert_array_equal(a.frames(e)[key], value, err_msg=key)
            np.testing.assert_array_equal(a.video_frames(e, "observation.images.wrist", np.arange(n)),
                                          b.video_frames(e, "observation.images.wrist", np.arange(n)))
        assert not list((store / ".staging" / "so101" / "episodes").glob(".tmp-*"))  # no leftovers


def test_writer_checks_a_copied_segment_against_the_rows(tmp_path):
    features = small_features(video=True, image=False)
    schema = DatasetSchema(fps=FPS, features=features, robot_type="arm")
    seg = tmp_path / "seg.mp4"
    encode_segment(np.zeros((5, 64, 64, 3), np.uint8), seg, FPS, VideoEncoding())
    cols = {"observation.state": np.zeros((6, 3), np.float32), "action": np.zeros((6, 2), np.float32),
            "observation.reward": np.zeros(6, np.float32)}
    with DatasetWriter(tmp_path / "store", "ds", schema) as w:
        with pytest.raises(StoreError, match="gives 5 frames for 6 rows"):
            w.add_episode(episode_key(0), cols, "t", segments={"observation.images.primary": seg})
        assert not w.done(episode_key(0))
        w.add_episode(episode_key(1), {k: v[:5] for k, v in cols.items()}, "t",
                      segments={"observation.images.primary": seg})
    assert validate_dataset(tmp_path / "store" / "ds")["frames"] == 5
