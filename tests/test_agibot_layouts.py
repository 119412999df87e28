"""AgiBot World proprio layouts as real files come: per-arm grippers, empty groups, full-length
action arrays whose index marks the commanded frames; and runs that skip episodes fail."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from converters.agibot import vectors
from converters.agibot.convert import NAME, AgibotOptions, run_agibot
from converters.agibot.layout import EpisodeSkip
from converters.agibot.proprio import read_proprio
from converters.agibot.raw_writer import PER_ARM_EMPTY, EpisodeSpec, real_index, write_release
from lola_data.cli import main
from lola_data.store import DatasetReader, validate_store

REAL_N = 1990  # the real May 2025 file: 1,990 frames, action/end and action/joint commanded on 1,925


def _h5(tmp_path, spec: EpisodeSpec):
    raw = write_release(tmp_path / "raw", {500: [spec]}, cameras=())
    return raw, raw / "proprio_stats" / "500" / str(spec.episode_id) / "proprio_stats.h5"


def test_a_real_size_per_arm_file_converts_with_named_vectors_and_commanded_masks(tmp_path):
    index = real_index(REAL_N)
    raw, h5 = _h5(tmp_path, EpisodeSpec(7, REAL_N, layout="per_arm",
                                        index={"action/end": index, "action/joint": index}))
    with h5py.File(h5) as f:  # the generated file is shaped as the real one
        assert "state/effector" not in f and f["state/left_effector/position"].shape == (REAL_N, 1)
        assert all(f[k].shape == (0,) for k in PER_ARM_EMPTY)
        assert f["action/end/position"].shape == (REAL_N, 2, 3) and f["action/end/index"].shape == (1925,)
        assert f["action/joint/index"][0] == 24 and f["action/joint/index"][-1] == REAL_N - 1
        assert f["state/end/wrench"].shape == (REAL_N, 12) and f["timestamp"].dtype == np.int64
        assert 33e6 < np.median(np.diff(f["timestamp"][()])) < 36e6
    report = run_agibot(raw, tmp_path / "store", AgibotOptions(progress=False, cameras=(), cache=False))
    key = "task-000500/episode-000000007"
    assert report["per_episode"][key] == {"layout": "per_arm", "frames": REAL_N, "copied_cameras": [],
                                          "uncommanded_frames": {"action/joint": 65, "action/end": 65},
                                          "timestamp_hz": 29.07}  # stored at 30 fps; the report says what it was
    r = DatasetReader(tmp_path / "store" / NAME)
    cols = r.frames(0, columns=["observation.state", "action", vectors.COMMANDED])
    state, action, mask = cols["observation.state"], cols["action"], cols[vectors.COMMANDED]
    with h5py.File(h5) as f:
        for i, arm in enumerate(vectors.ARMS):  # per-arm grippers fill the same slots, the action inverted
            s = state[:, vectors.STATE_NAMES.index(f"{arm}_gripper_opening_mm")]
            a = action[:, vectors.ACTION_NAMES.index(f"{arm}_gripper_open")]
            assert np.allclose(s, f[f"state/{arm}_effector/position"][:, 0])
            assert np.allclose(a, 1 - f[f"action/{arm}_effector/position"][:, 0])
        joint = f["action/joint/position"][()]
    j = vectors.ACTION_NAMES.index("right_joint_3")
    commanded = np.isin(np.arange(REAL_N), index)
    assert np.array_equal(mask[:, j], commanded) and mask[:, vectors.ACTION_NAMES.index("left_gripper_open")].all()
    assert np.allclose(action[commanded, j], joint[commanded, 9])  # commands as sent
    gap = int(np.flatnonzero(~commanded[24:])[0]) + 24  # an uncommanded frame after the first command
    assert action[gap, j] == action[gap - 1, j] and joint[gap, 9] == 0  # holds the last, not the blank row
    assert np.all(action[:24, j] == action[24, j])  # before any command: the first
    assert not mask[:, vectors.ACTION_NAMES.index("base_yaw_rate")].any()  # no base velocity group at all
    validate_store(tmp_path / "store")


@pytest.mark.parametrize("edit, reason", [
    (lambda f: f.create_dataset("state/effector/position", data=np.ones((12, 2))), "gripper state in both"),
    (lambda f: [f.__delitem__(k) for k in ("state/left_effector/position", "state/right_effector/position")],
     "gripper state in neither"),
    (lambda f: (f.__delitem__("action/end/index"), f.create_dataset("action/end/index", data=[3, 2, 5])),
     "action/end/index is not increasing: [0] = 3, then [1] = 2"),
    (lambda f: (f.__delitem__("action/end/index"), f.create_dataset("action/end/index", data=[3, 5, 12])),
     "action/end/index[2] = 12 is outside the episode's frames [0, 12)"),
    (lambda f: (f.__delitem__("action/end/index"), f.create_dataset("action/end/index", data=[-1, 4, 7])),
     "action/end/index[0] = -1 is outside the episode's frames [0, 12)"),
    (lambda f: (f.__delitem__("action/joint/position"),
                f.create_dataset("action/joint/position", data=np.ones((4, 14)))),
     "action/joint/position has 4 rows and action/joint/index 9 entries for 12 frames"),
])
def test_unreadable_layouts_and_indexes_are_skipped_with_the_groups_named(tmp_path, edit, reason):
    _, h5 = _h5(tmp_path, EpisodeSpec(1, 12, layout="per_arm", index={"action/end": list(range(3, 12)),
                                                                        "action/joint": list(range(3, 12))}))
    with h5py.File(h5, "a") as f:
        edit(f)
    with h5py.File(h5) as f, pytest.raises(EpisodeSkip, match="task 500 episode 1: ") as exc:
        read_proprio(f, "task 500 episode 1", 500)
    assert reason in str(exc.value)


def test_empty_card_groups_do_not_hide_per_arm_grippers_and_1d_grippers_read(tmp_path):
    _, h5 = _h5(tmp_path, EpisodeSpec(1, 12, layout="per_arm"))
    with h5py.File(h5, "a") as f:
        for side in ("state", "action"):
            f[f"{side}/effector/position"] = np.zeros((0,), np.float32)  # the card's group, present but empty
        left = f["state/left_effector/position"][:, 0]
        del f["state/left_effector/position"]
        f["state/left_effector/position"] = left  # [N] instead of [N, 1]
    with h5py.File(h5) as f:
        p = read_proprio(f, "task 500 episode 1", 500)
    assert p.layout == "per_arm"
    assert np.array_equal(p.state[:, vectors.STATE_NAMES.index("left_gripper_opening_mm")], left)


def test_an_empty_index_beside_a_full_length_array_is_said_not_silent(tmp_path):
    _, h5 = _h5(tmp_path, EpisodeSpec(1, 12, layout="per_arm"))
    with h5py.File(h5, "a") as f:
        f["action/end/index"] = np.zeros((0,), np.int64)
    with h5py.File(h5) as f:
        p = read_proprio(f, "task 500 episode 1", 500)
    assert p.commanded[:, :-2].all() and p.uncommanded == {}  # all but the base velocity (no such group)
    assert "action/end/index is empty: every frame of the full-length action/end arrays counts as commanded" in p.notes


def test_a_release_mixing_both_layouts_converts_every_episode_with_no_flags(tmp_path, capsys):
    index = real_index(30, first=4, gaps=2)
    raw = write_release(tmp_path / "raw", {327: [EpisodeSpec(1, 20)],
                                           390: [EpisodeSpec(2, 30, layout="per_arm", index={"action/end": index})]},
                        cameras=("head",))
    assert main(["convert", "agibot", str(raw), "--out", str(tmp_path / "s"), "--cameras", "head", "--no-cache"]) == 0
    assert "2 episodes (effector 1, per_arm 1), 50 frames" in capsys.readouterr().out
    r = DatasetReader(tmp_path / "s" / NAME)
    mask = r.frames(1, columns=[vectors.COMMANDED])[vectors.COMMANDED]
    assert np.array_equal(mask[:, vectors.ACTION_NAMES.index("left_ee_x")], np.isin(np.arange(30), index))
    assert mask[:, vectors.ACTION_NAMES.index("left_joint_1")].all() and r.num_episodes == 2


def _bad_release(tmp_path):
    return write_release(tmp_path / "raw", {391: [EpisodeSpec(10, 12, long_action=True),
                                                  EpisodeSpec(11, 12, long_action=True),
                                                  EpisodeSpec(12, 12, drop_video="head")],
                                            392: [EpisodeSpec(1, 12, layout="per_arm")]}, cameras=("head",))


def _error_lines(stderr: str) -> list[str]:
    """The CLI's error lines, without the progress bar's output."""
    return [line for line in stderr.splitlines() if line.startswith("lola-data:")]


def test_a_run_that_skips_every_episode_fails_with_a_one_line_summary(tmp_path, capsys):
    raw = _bad_release(tmp_path)
    for extra in ([], ["--skip-bad"]):
        args = ["convert", "agibot", str(raw), "--out", str(tmp_path / "s"), "--tasks", "391", "--cameras", "head",
                "--no-cache", *extra]
        assert main(args) == 1
        err = _error_lines(capsys.readouterr().err)
        assert len(err) == 1 and "every one of the 3 episode(s) was skipped, nothing converted" in err[0]
        assert "2 x action/joint/position has N rows, more than the N frames (corrupt)" in err[0]
        assert "1 x video head_color.mp4 is missing" in err[0]


def test_partial_skips_fail_unless_skip_bad_accepts_them(tmp_path, capsys):
    raw, store = _bad_release(tmp_path), tmp_path / "s"
    args = ["convert", "agibot", str(raw), "--out", str(store), "--cameras", "head", "--no-cache"]
    assert main(args) == 1
    err = _error_lines(capsys.readouterr().err)
    assert len(err) == 1 and "3 of 4 episodes skipped" in err[0] and "--skip-bad accepts the skips" in err[0]
    assert DatasetReader(store / NAME).num_episodes == 1  # the good episode is converted all the same
    assert main([*args, "--skip-bad"]) == 0
    assert "0 episodes (none), 0 frames" in capsys.readouterr().out  # resumed: nothing left to convert
    validate_store(store)


def test_uncommanded_action_values_are_masked_in_the_stream(tmp_path):
    """A held command is a real value in the store, but no training target: action_mask is False there."""
    from lola_data.cache import build_store_cache
    from lola_data.stream.loader import StreamPlan
    from stream_helpers import spec_text

    index = real_index(30, first=4, gaps=2)
    raw = write_release(tmp_path / "raw", {390: [EpisodeSpec(2, 30, layout="per_arm", index={"action/end": index})]},
                        cameras=("head",))
    store = tmp_path / "s"
    run_agibot(raw, store, AgibotOptions(cameras=("head",), cache=False))
    build_store_cache(store, progress=False)
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text([{"name": NAME, "weight": 1}], views=["primary"],
                              action_horizon=4, state_width=48, action_width=48))
    plan = StreamPlan(store, spec)
    b = plan.assembler.batch(plan.schedule.rows(0))
    ee_x = vectors.ACTION_NAMES.index("left_ee_x")
    joint = vectors.ACTION_NAMES.index("left_joint_1")
    for i in range(len(b["instruction"])):
        t = int(b["frame_index"][i])
        n = min(4, 30 - t)
        assert b["action_mask"][i, :n, ee_x].tolist() == np.isin(np.arange(t, t + n), index).tolist()
        assert b["action_mask"][i, :n, joint].all()
