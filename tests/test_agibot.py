"""AgiBot World: raw releases generated in the documented layout with h5py and PyAV."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import av
import numpy as np
import pytest

from converters.agibot import vectors
from converters.agibot.convert import NAME, AgibotOptions, run_agibot
from converters.agibot.raw_writer import EpisodeSpec, column_value, real_index, write_release
from lola_data.cli import main
from lola_data.store import DatasetReader, validate_store
from lola_data.store.seal import read_ledger

PER_ARM_INDEX = real_index(40, first=6, gaps=3)  # full-length arrays, commands on 31 of 40 frames
GOOD = {327: [EpisodeSpec(1, 30), EpisodeSpec(2, 24, short_action={"action/end": 7})],
        390: [EpisodeSpec(5, 18, video_codec="libx264"), EpisodeSpec(6, 40, layout="per_arm",
                                              index={"action/end": PER_ARM_INDEX, "action/joint": PER_ARM_INDEX})]}
BAD = {391: [EpisodeSpec(10, 20, long_action=True), EpisodeSpec(11, 20, video_frames=18),
             EpisodeSpec(12, 15, drop_video="hand_left"), EpisodeSpec(13, 12, dexterous=True),
             EpisodeSpec(14, 12, tactile=True), EpisodeSpec(15, 12, layout="per_arm", dexterous=True)]}


@pytest.fixture(scope="module")
def converted(tmp_path_factory):
    root = tmp_path_factory.mktemp("agibot")
    raw = write_release(root / "raw", {**GOOD, **BAD})
    report = run_agibot(raw, root / "store", AgibotOptions(progress=False, skip_bad=True))
    return raw, root / "store", report


def _commanded(spec: EpisodeSpec, group: str) -> np.ndarray | None:
    """The frames the generated release says `group` sent commands on (None: every frame)."""
    if group in spec.short_action:
        return np.linspace(0, spec.frames - 1, spec.short_action[group]).round().astype(int)
    return np.asarray(spec.index[group]) if group in spec.index else None


def _expected(key: str, col: int, n: int, index: np.ndarray | None = None) -> np.ndarray:
    t = np.arange(n, dtype=np.float64)
    if index is None:
        v = column_value(key, col, t)
    else:  # commands at `index`, held until the next one (the first before any)
        sent = column_value(key, col, index.astype(np.float64))
        v = sent[np.maximum(np.searchsorted(index, t, side="right") - 1, 0)]
    return 1 - v if key in vectors.INVERTED else v


def _check_episode(r: DatasetReader, i: int, spec: EpisodeSpec) -> None:
    """Every named dimension holds its source column; commanded frames are exactly the index's."""
    cols = r.frames(i, columns=["observation.state", "action", vectors.COMMANDED])
    for (key, name, col), got in zip(vectors.STATE[spec.layout], cols["observation.state"].T):
        assert np.allclose(got, _expected(key, col, spec.frames), atol=1e-4), (i, name)
    for (key, name, col), got, mask in zip(vectors.ACTION[spec.layout], cols["action"].T, cols[vectors.COMMANDED].T):
        group = key.rsplit("/", 1)[0]
        index = _commanded(spec, group)
        if spec.layout == "per_arm" and key == "action/robot/velocity":  # not in that layout: zeros, never sent
            assert not got.any() and not mask.any(), (i, name)
            continue
        assert np.allclose(got, _expected(key, col, spec.frames, index), atol=1e-4), (i, name)
        want = np.ones(spec.frames, bool) if index is None else np.isin(np.arange(spec.frames), index)
        assert np.array_equal(mask, want), (i, name)


def test_values_land_in_their_named_dimensions_in_both_layouts(converted):
    _, store, report = converted
    r = DatasetReader(store / NAME)
    assert r.features["observation.state"].names == vectors.STATE_NAMES
    assert r.features["action"].names == r.features[vectors.COMMANDED].names == vectors.ACTION_NAMES
    specs = [e for t in sorted(GOOD) for e in GOOD[t]]
    assert r.num_episodes == len(specs)
    for i, spec in enumerate(specs):
        _check_episode(r, i, spec)
    r.close()
    assert report["layouts"] == {"effector": 3, "per_arm": 1}
    per = report["per_episode"]
    assert {k: per["task-000390/episode-000000006"][k] for k in ("layout", "frames", "uncommanded_frames")} == {
        "layout": "per_arm", "frames": 40, "uncommanded_frames": {"action/joint": 9, "action/end": 9}}
    assert per["task-000327/episode-000000002"]["uncommanded_frames"] == {"action/end": 17}
    assert per["task-000327/episode-000000001"]["layout"] == "effector"
    assert per["task-000327/episode-000000001"]["uncommanded_frames"] == {}


def _source_frames(raw, task: int, episode: int, cam: str) -> np.ndarray:
    with av.open(str(raw / "observations" / str(task) / str(episode) / "videos" / f"{cam}_color.mp4")) as c:
        return np.stack([f.to_ndarray(format="rgb24") for f in c.decode(video=0)])


def test_source_av1_is_copied_frame_exact_and_other_streams_re_encoded(converted):
    raw, store, report = converted
    r = DatasetReader(store / NAME)
    specs = [(t, e) for t in sorted(GOOD) for e in GOOD[t]]
    for i, (task, spec) in enumerate(specs):
        copied = spec.video_codec == "libsvtav1"
        assert report["per_episode"][f"task-{task:06d}/episode-{spec.episode_id:09d}"]["copied_cameras"] == (
            ["head", "hand_left", "hand_right"] if copied else [])
        for cam, view in (("head", "primary"), ("hand_right", "wrist_right")):
            src = _source_frames(raw, task, spec.episode_id, cam)
            got = r.video_frames(i, f"observation.images.{view}", list(range(spec.frames)))
            if copied:  # the source's own packets: decoded back bit for bit, in any order
                assert np.array_equal(got, src), (i, cam)
                assert np.array_equal(r.video_frames(i, f"observation.images.{view}", [spec.frames - 1, 0, 5]),
                                      src[[spec.frames - 1, 0, 5]])
            else:  # h264 source: re-encoded into the same AV1 stream, lossy but close
                assert not np.array_equal(got, src) and np.abs(got.astype(int) - src).mean() < 8, (i, cam)
    assert report["video_segments"] == {"copied": 9, "re-encoded": 3}
    assert any("head: re-encoded, not copied: head_color.mp4 is h264 yuv420p, the store's videos are av1 yuv420p"
               in n for n in report["notes"]["task-000390/episode-000000005"])


def test_gripper_state_and_action_both_grow_toward_open(converted):
    _, store, _ = converted
    cols = DatasetReader(store / NAME).frames(0, columns=["observation.state", "action"])
    s = cols["observation.state"][:, vectors.STATE_NAMES.index("left_gripper_opening_mm")]
    a = cols["action"][:, vectors.ACTION_NAMES.index("left_gripper_open")]
    assert s[0] > s[-1] and a[0] > a[-1] and np.corrcoef(s, a)[0, 1] > 0.9  # both fall as it closes


def test_subtask_text_per_frame_follows_the_segments(converted):
    raw, store, _ = converted
    r = DatasetReader(store / NAME)
    for i, (task, spec) in enumerate([(t, e) for t in sorted(GOOD) for e in GOOD[t]]):
        meta = next(m for m in json.loads((raw / "task_info" / f"task_{task}.json").read_text())
                    if m["episode_id"] == spec.episode_id)
        want = [meta["task_name"]] * spec.frames
        for seg in meta["label_info"]["action_config"]:
            want[seg["start_frame"]:seg["end_frame"]] = [seg["action_text"]] * (seg["end_frame"] - seg["start_frame"])
        got = [r.tasks[t] for t in r.frames(i, columns=["task_index"])["task_index"]]
        assert got == want
    lines = [json.loads(x) for x in (store / NAME / "lola" / "agibot_episodes.jsonl").read_text().splitlines()]
    assert [x["episode_id"] for x in lines] == [1, 2, 5, 6] and lines[0]["init_scene_text"].startswith("a table")
    assert [x["proprio_layout"] for x in lines] == ["effector"] * 3 + ["per_arm"]
    assert lines[3]["uncommanded_frames"] == {"action/joint": 9, "action/end": 9}


def test_corrupt_and_unsupported_episodes_are_skipped_with_reasons(converted):
    _, store, report = converted
    reasons = {s["key"].split("/")[1]: s["reason"] for s in report["skipped"]}
    assert len(reasons) == 6
    assert "more than the 20 frames (corrupt)" in reasons["episode-000000010"]
    assert "has 18 frames, proprio_stats.h5 has 20" in reasons["episode-000000011"]
    assert "hand_left_color.mp4 is missing" in reasons["episode-000000012"]
    assert "dexterous-hand" in reasons["episode-000000013"] and "task 391" in reasons["episode-000000013"]
    assert "visuo-tactile" in reasons["episode-000000014"]
    assert "dexterous-hand" in reasons["episode-000000015"] and "state/left_effector/position is 10-d" in \
        reasons["episode-000000015"]
    assert any("7 of 24 frames commanded (action/end/index, short arrays)" in n
               for n in report["notes"]["task-000327/episode-000000002"])
    validate_store(store)


def test_resume_after_a_kill_gives_exactly_the_expected_episodes(tmp_path):
    raw = write_release(tmp_path / "raw", {400: [EpisodeSpec(e, 20) for e in range(10)]})
    store = tmp_path / "store"
    cmd = [sys.executable, "-m", "lola_data.cli", "convert", "agibot", str(raw), "--out", str(store), "--no-cache"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    staged = store / ".staging" / NAME / "episodes"
    deadline = time.time() + 120
    while time.time() < deadline and len(list(staged.glob("ep-*"))) < 3 and proc.poll() is None:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert main(["convert", "agibot", str(raw), "--out", str(store), "--no-cache"]) == 0
    keys = list(read_ledger(store / NAME).values())
    assert keys == [f"task-000400/episode-{e:09d}" for e in range(10)]
    validate_store(store)


def test_ray_with_two_workers_gives_the_in_process_store(tmp_path, converted):
    raw, store, _ = converted
    report = run_agibot(raw, tmp_path / "ray", AgibotOptions(progress=False, ray=True, workers=2, cache=False,
                                                             skip_bad=True))
    assert len(report["skipped"]) == 6
    a, b = DatasetReader(store / NAME), DatasetReader(tmp_path / "ray" / NAME)
    assert a.num_episodes == b.num_episodes == 4
    keys = ["action", vectors.COMMANDED, "task_index"]
    for i in range(4):
        x, y = a.frames(i, columns=keys), b.frames(i, columns=keys)
        assert all(np.array_equal(x[k], y[k]) for k in keys)


def test_not_a_release_and_unknown_task_are_one_line_errors(tmp_path, capsys, converted):
    raw, _, _ = converted
    assert main(["convert", "agibot", str(tmp_path), "--out", str(tmp_path / "s")]) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "not an AgiBot World raw release" in err
    assert main(["convert", "agibot", str(raw), "--out", str(tmp_path / "s"), "--tasks", "999"]) == 1
    assert "task_999.json: no such task (tasks here: 327, 390, 391)" in capsys.readouterr().err
