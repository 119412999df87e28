"""Recorder -> MCAP -> converter round trip, and the converter on franka_ros2-style rosbag2 bags."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from converters.franka.convert import ACTION_NAMES, NAME, STATE_NAMES, FrankaOptions, run_franka
from franka_helpers import TOPIC_MAP, record_scripted, write_franka_bag
from lola_data.cli import main
from lola_data.store import DatasetReader, validate_store
from teleop import kinematics as kin


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    root = tmp_path_factory.mktemp("franka")
    logs = root / "logs"
    logs.mkdir()
    info = [record_scripted(logs / f"episode_{i}.mcap", start_ns=1_700_000_000_000_000_000 + i * 10**12)
            for i in range(2)]
    report = run_franka(logs, root / "store", FrankaOptions(progress=False))
    return logs, root / "store", info, report


def _recorded_messages(path: Path) -> dict:
    out: dict = {}
    with AnyReader([path]) as r:
        for conn, t, raw in r.messages():
            msg = r.deserialize(raw, conn.msgtype)
            out.setdefault(conn.topic, []).append(msg)
    return out


def test_round_trip_state_actions_cameras_and_subtasks(recorded):
    logs, store, info, report = recorded
    validate_store(store)
    r = DatasetReader(store / NAME)
    assert r.fps == 20 and r.num_episodes == 2
    assert r.features["observation.state"].names == STATE_NAMES and r.features["action"].names == ACTION_NAMES
    assert set(r.features.video_keys) == {f"observation.images.{v}" for v in ("primary", "secondary", "top", "wrist")}
    for e, log in enumerate(sorted(logs.glob("*.mcap"))):
        msgs = _recorded_messages(log)
        joints = np.array([x.position for x in msgs["/franka/joint_states"]])
        width = np.array([x.position.sum() for x in msgs["/franka_gripper/joint_states"]])
        pos = np.array([[x.pose.position.x, x.pose.position.y, x.pose.position.z]
                        for x in msgs["/franka_robot_state_broadcaster/current_pose"]])
        n = len(joints) - 1  # the recorder's 20 Hz ticks are the frames; the last has no next frame
        cols = r.frames(e, columns=["observation.state", "action", "task_index"])
        assert r.episode(e).length == n == info[e]["record_steps"] - 1
        assert info[e]["timing"]["control"]["iterations"] == info[e]["control_steps"]  # the script ran out first
        assert np.allclose(cols["observation.state"][:, :7], joints[:n], atol=1e-6)
        assert np.allclose(cols["observation.state"][:, 7], width[:n], atol=1e-6)
        assert np.allclose(cols["observation.state"][:, 8:11], pos[:n], atol=1e-6)
        assert np.allclose(cols["action"][:, :3], pos[1:] - pos[:-1], atol=1e-6)
        assert np.allclose(cols["action"][:, 6], np.clip(width[1:] / 0.08, 0, 1), atol=1e-6)
        tasks = [r.tasks[t] for t in cols["task_index"]]
        mark = info[e]["subtask_marks"][0]
        want = ["reach the block" if k / 20 < mark - 1e-9 else "carry it over" for k in range(n)]
        assert tasks == want
    lines = [json.loads(x) for x in (store / NAME / "lola" / "franka_episodes.jsonl").read_text().splitlines()]
    assert lines[0]["instruction"] == "put the block in the bowl" and lines[0]["marks_s"] == info[0]["subtask_marks"]
    assert all(not log["dropped"] for log in report["logs"])
    timing = report["logs"][0]["teleop_timing"]  # the recorder's timing record, carried into the report
    assert timing["control"]["nominal_hz"] == 50 and timing["record"]["nominal_hz"] == 20


def _expected_frames(stamps: dict, tol: dict, jump_at_ns: int | None, fps: int = 20) -> tuple[int, dict]:
    """The converter's rule, computed here with plain loops: frames of 1/fps from the arm's first
    stamp to its last per clock segment; a frame is kept when every stream's latest message at or
    before it is within its tolerance."""
    arm = stamps["/franka/joint_states"]
    segments = [(min(arm), max(arm))] if jump_at_ns is None else \
        [(min(t for t in arm if t < jump_at_ns), max(t for t in arm if t < jump_at_ns)),
         (min(t for t in arm if t >= jump_at_ns), max(t for t in arm if t >= jump_at_ns))]
    kept, dropped = 0, {}
    for lo, hi in segments:
        period = 1e9 / fps
        k = 0
        while lo + round(k * period) <= hi:
            t = lo + round(k * period)
            ok = True
            for topic, role in tol.items():
                same_side = (lambda s: (s < jump_at_ns) == (t < jump_at_ns)) if jump_at_ns else (lambda s: True)
                prior = [s for s in stamps[topic] if s <= t and same_side(s)]
                if not prior:
                    reason = "missing"
                elif t - max(prior) > role[1]:
                    reason = "stale"
                else:
                    continue
                if ok:
                    dropped[f"{role[0]} {reason}"] = dropped.get(f"{role[0]} {reason}", 0) + 1
                ok = False
            kept += ok
            k += 1
    return kept, dropped


def test_franka_ros2_bag_with_jitter_drops_a_15hz_gripper_and_a_clock_jump(tmp_path):
    bag = tmp_path / "bag"
    stamps = write_franka_bag(bag, jump_at_s=2.0, jump_s=5.0, camera_gap=(1.0, 1.3))
    (tmp_path / "topics.yaml").write_text(TOPIC_MAP)
    report = run_franka(bag, tmp_path / "store", FrankaOptions(topics=tmp_path / "topics.yaml", progress=False,
                                                               instruction="wipe the table"))
    log = report["logs"][0]
    start = min(stamps["/franka/joint_states"])
    tol = {"/franka/joint_states": ("arm", 0.1e9), "/franka_gripper/joint_states": ("gripper", 0.1e9),
           "/franka_robot_state_broadcaster/current_pose": ("pose", 0.1e9),
           "/camera/color/image_raw/compressed": ("camera:primary", 0.05e9)}
    kept, dropped = _expected_frames(stamps, tol, start + int(2.0e9) + int(5.0e9) - int(0.01e9))
    assert log["clock_jumps"] == 1
    assert log["dropped"] == dropped and sum(dropped.values()) > 0
    assert log["grid_frames"] - sum(log["dropped"].values()) == kept
    r = DatasetReader(tmp_path / "store" / NAME)
    assert r.num_frames == log["frames"] == kept - log["runs"]  # each run loses its last frame (no next pose)
    assert r.num_episodes == log["runs"] >= 3  # the camera outage and the clock jump both split the log
    assert set(r.tasks) == {"wipe the table"}
    validate_store(tmp_path / "store")


def test_a_ros2_bag_without_franka_topics_says_what_it_found_and_needs(tmp_path, capsys):
    from franka_helpers import write_chatter_bag

    write_chatter_bag(tmp_path / "chatter")
    assert main(["convert", "franka", str(tmp_path / "chatter"), "--out", str(tmp_path / "s")]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]  # (after the progress bar)
    assert err.startswith("lola-data: error: ") and "missing topics for arm: one of /franka/joint_states" in err
    assert "gripper: one of /franka_gripper/joint_states" in err and "/chatter (std_msgs/msg/String)" in err
    assert not (tmp_path / "s" / NAME).exists()


def test_a_truncated_mcap_converts_what_is_recoverable_or_fails_clearly(tmp_path, capsys):
    log = tmp_path / "episode.mcap"
    record_scripted(log)
    data = log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:len(data) // 2])
    assert main(["convert", "franka", str(cut), "--out", str(tmp_path / "s")]) == 0
    out = capsys.readouterr().err
    assert "warning: cut.mcap: truncated or damaged after" in out
    r = DatasetReader(tmp_path / "s" / NAME)
    assert 0 < r.num_frames < 60
    validate_store(tmp_path / "s")
    stub = tmp_path / "stub.mcap"
    stub.write_bytes(data[:40])
    assert main(["convert", "franka", str(stub), "--out", str(tmp_path / "s2")]) == 1
    assert "stub.mcap" in capsys.readouterr().err
    assert not (tmp_path / "s2" / NAME).exists()


def test_cli_records_a_scripted_episode(tmp_path, capsys):
    script = tmp_path / "s.yaml"
    script.write_text("profile: xpad\nsteps:\n  - {seconds: 0.5, left_y: 1.0}\n  - {seconds: 0.2, buttons: [b]}\n")
    out = tmp_path / "e.mcap"
    assert main(["teleop", "record", "--input", f"scripted:{script}", "--out", str(out), "--instruction", "go",
                 "--seconds", "5"]) == 0
    # B's press at 0.5 s ends it: control ticks 0, 0.02, ..., 0.5 at 50 Hz; proprio 0, 0.05, ..., 0.45 at 20 Hz
    assert "recorded 26 control steps, 10 proprio records" in capsys.readouterr().out
    pos = [np.array([x.pose.position.x for x in _recorded_messages(out)["/franka_robot_state_broadcaster/current_pose"]])]
    assert pos[0][-1] > pos[0][0] + 0.03  # the stick moved the arm forward
    assert kin.Q_READY.shape == (7,)


def test_json_channels_in_a_bare_mcap(tmp_path):
    """Non-ROS loggers: JSON-encoded channels with ROS field names convert too (no cameras here)."""
    import json as js

    from mcap.writer import Writer

    path = tmp_path / "json_log.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema(name="JointState", encoding="jsonschema", data=b"{}")
        arm = w.register_channel("/franka/joint_states", "json", sid)
        grip = w.register_channel("/franka_gripper/joint_states", "json", sid)
        for k in range(30):  # 20 Hz arm and gripper for 1.5 s
            t = 10**18 + k * 50_000_000
            stamp = {"sec": t // 10**9, "nanosec": t % 10**9}
            q = (kin.Q_READY + 0.01 * k).tolist()
            w.add_message(arm, log_time=t, publish_time=t, data=js.dumps(
                {"header": {"stamp": stamp}, "name": [f"fr3_joint{j}" for j in range(1, 8)], "position": q}).encode())
            w.add_message(grip, log_time=t, publish_time=t, data=js.dumps(
                {"header": {"stamp": stamp}, "name": ["fr3_finger_joint1", "fr3_finger_joint2"], "position": [0.03, 0.03]}).encode())
        w.finish()
    run_franka(path, tmp_path / "store", FrankaOptions(progress=False, instruction="json", cameras="none"))
    r = DatasetReader(tmp_path / "store" / NAME)
    assert r.num_frames == 29 and not r.features.video_keys
    state = r.frames(0, columns=["observation.state"])["observation.state"]
    assert np.allclose(state[:, :7], kin.Q_READY + 0.01 * np.arange(29)[:, None], atol=1e-6)
    assert np.allclose(state[:, 8:11], [kin.fk(kin.Q_READY + 0.01 * k)[:3, 3] for k in range(29)], atol=1e-6)  # FK


def test_replaying_recorded_joy_reproduces_the_episode(tmp_path):
    from teleop.inputs import ReplayInput
    from teleop.recorder import record
    from teleop.sim import SimFranka

    first = tmp_path / "first.mcap"
    record_scripted(first)
    again = tmp_path / "again.mcap"
    record(SimFranka(height=96, width=128), ReplayInput(first), again, "again", seconds=10)
    a = _recorded_messages(first)["/franka/joint_states"]
    b = _recorded_messages(again)["/franka/joint_states"]
    n = min(len(a), len(b))
    assert n > 40 and np.allclose([x.position for x in a[:n]], [x.position for x in b[:n]], atol=1e-9)


def _proto_types():
    """Protobuf messages built from descriptors (no generated code): a JointState-shaped one, and
    Foxglove's CompressedImage and RawImage with the field numbers of foxglove/schemas."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory, timestamp_pb2

    F = descriptor_pb2.FieldDescriptorProto
    pool = descriptor_pool.DescriptorPool()
    pool.AddSerializedFile(timestamp_pb2.DESCRIPTOR.serialized_pb)
    layouts = {"lola_test.JointState": [("timestamp", 1, "ts"), ("name", 2, F.TYPE_STRING, F.LABEL_REPEATED),
                                        ("position", 3, F.TYPE_DOUBLE, F.LABEL_REPEATED)],
               "foxglove.CompressedImage": [("timestamp", 1, "ts"), ("frame_id", 4, F.TYPE_STRING),
                                            ("data", 2, F.TYPE_BYTES), ("format", 3, F.TYPE_STRING)],
               "foxglove.RawImage": [("timestamp", 1, "ts"), ("frame_id", 7, F.TYPE_STRING), ("width", 2, F.TYPE_FIXED32),
                                     ("height", 3, F.TYPE_FIXED32), ("encoding", 4, F.TYPE_STRING),
                                     ("step", 5, F.TYPE_FIXED32), ("data", 6, F.TYPE_BYTES)]}
    out = {}
    for full, fields in layouts.items():
        package, name = full.split(".")
        fd = descriptor_pb2.FileDescriptorProto(name=f"{package}/{name}.proto", package=package, syntax="proto3")
        fd.dependency.append("google/protobuf/timestamp.proto")
        mt = fd.message_type.add(name=name)
        for fname, number, kind, *label in fields:
            if kind == "ts":
                mt.field.add(name=fname, number=number, type=F.TYPE_MESSAGE, type_name=".google.protobuf.Timestamp")
            else:
                mt.field.add(name=fname, number=number, type=kind, label=label[0] if label else F.LABEL_OPTIONAL)
        pool.Add(fd)
        out[name] = message_factory.GetMessageClass(pool.FindMessageTypeByName(full))
    return out


def test_protobuf_channels_with_foxglove_cameras(tmp_path):
    """A protobuf logger's joint states decode through their own descriptors; FK gives the pose;
    Foxglove CompressedImage and RawImage channels become views with --cameras auto."""
    from mcap_protobuf.writer import Writer

    types = _proto_types()
    path = tmp_path / "proto_log.mcap"
    jpeg = cv2.imencode(".jpg", np.full((32, 48, 3), (40, 90, 200), np.uint8))[1].tobytes()  # BGR
    rgb = np.zeros((32, 48, 3), np.uint8) + np.array([30, 160, 90], np.uint8)
    with open(path, "wb") as f:
        w = Writer(f)
        for k in range(20):
            t = 10**18 + k * 50_000_000
            msgs = [("/franka/joint_states", types["JointState"](name=[f"fr3_joint{j}" for j in range(1, 8)],
                                                                 position=(kin.Q_READY + 0.01 * k).tolist())),
                    ("/franka_gripper/joint_states", types["JointState"](name=["fr3_finger_joint1", "fr3_finger_joint2"],
                                                                         position=[0.02, 0.02])),
                    ("/scene_camera/compressed", types["CompressedImage"](data=jpeg, format="jpeg")),
                    ("/wrist_camera/raw", types["RawImage"](width=48, height=32, encoding="rgb8", step=48 * 3,
                                                            data=rgb.tobytes()))]
            for topic, msg in msgs:
                msg.timestamp.FromNanoseconds(t)
                w.write_message(topic, msg, log_time=t, publish_time=t)
        w.finish()
    run_franka(path, tmp_path / "store", FrankaOptions(progress=False, instruction="proto", cameras="auto", cache=False))
    r = DatasetReader(tmp_path / "store" / NAME)
    state = r.frames(0, columns=["observation.state"])["observation.state"]
    assert len(state) == 19 and np.allclose(state[:, 7], 0.04)
    assert np.allclose(state[:, :7], kin.Q_READY + 0.01 * np.arange(19)[:, None], atol=1e-6)
    assert set(r.features.video_keys) == {"observation.images.primary", "observation.images.wrist"}
    assert np.abs(r.video_frames(0, "observation.images.primary", [2])[0].reshape(-1, 3).mean(0) - (200, 90, 40)).max() < 12
    assert np.abs(r.video_frames(0, "observation.images.wrist", [2])[0].reshape(-1, 3).mean(0) - (30, 160, 90)).max() < 12


def test_pose_from_the_franka_robot_state_topic(tmp_path):
    """franka_ros2's robot-state broadcaster: the EE pose is FrankaRobotState.o_t_ee (here a
    definition reduced to the fields the converter reads; the bag embeds it, as rosbag2 does)."""
    from franka_helpers import write_robot_state_bag

    offset = np.array([0.0, 0.0, 0.05])  # differs from FK, so the test sees which one was used
    write_robot_state_bag(tmp_path / "bag", pose_offset=offset)
    run_franka(tmp_path / "bag", tmp_path / "store", FrankaOptions(progress=False, instruction="rs", cameras="none"))
    got = DatasetReader(tmp_path / "store" / NAME).frames(0, columns=["observation.state"])["observation.state"]
    want = np.array([kin.fk(kin.Q_READY + 0.01 * k)[:3, 3] + offset for k in range(9)])
    assert np.allclose(got[:, 8:11], want, atol=1e-6)


def _lines(capsys) -> list[str]:
    return [x for x in capsys.readouterr().err.splitlines() if x.startswith("lola-data")]


def test_franka_ros2_cameras_with_free_names_are_an_error_naming_them_then_auto_or_a_map(tmp_path, capsys):
    from franka_helpers import RIG_CAMERAS, write_rig_bag

    bag = tmp_path / "rig"
    write_rig_bag(bag, depth=True)
    assert main(["convert", "franka", str(bag), "--out", str(tmp_path / "s0")]) == 1
    err = _lines(capsys)
    assert len(err) == 1 and err[0].startswith(f"lola-data: error: {bag}: camera primary, secondary, top, wrist: ")
    assert all(t in err[0] for t in RIG_CAMERAS) and "--cameras auto" in err[0]
    assert ("`cameras: {primary: /cam_right/image/compressed, secondary: /cam_left/image/compressed, "
            "top: /cam_top/image/compressed, wrist: /cam_wrist/image/compressed}`") in err[0]
    assert not (tmp_path / "s0" / NAME).exists()
    shipped = Path(__file__).resolve().parents[1] / "converters/franka/topic_maps/franka_ros2_cam_views.yaml"
    for k, extra in enumerate((["--cameras", "auto"], ["--topics", str(shipped)])):
        store = tmp_path / f"s{k + 1}"
        assert main(["convert", "franka", str(bag), "--out", str(store), "--no-cache", *extra]) == 0
        cap = capsys.readouterr()
        assert [x for x in cap.err.splitlines() if x.startswith("lola-data")] == [
            "lola-data: warning: rig: image topics in no camera view: /cam_top/depth/image_raw (sensor_msgs/msg/Image)"]
        assert ("rig: cameras primary <- /cam_right/image/compressed, secondary <- /cam_left/image/compressed, "
                "top <- /cam_top/image/compressed, wrist <- /cam_wrist/image/compressed" in cap.out) == (k == 0)
        r = DatasetReader(store / NAME)
        want = {"primary": "/cam_right/image/compressed", "secondary": "/cam_left/image/compressed",
                "top": "/cam_top/image/compressed", "wrist": "/cam_wrist/image/compressed"}
        assert set(r.features.video_keys) == {f"observation.images.{v}" for v in want}
        for view, topic in want.items():  # each view shows its own camera's colour
            img = r.video_frames(0, f"observation.images.{view}", [3])[0]
            assert np.abs(img.reshape(-1, 3).mean(0) - RIG_CAMERAS[topic]).max() < 12, view
        report = json.loads(sorted((store / ".reports").glob("convert-franka-*.json"))[-1].read_text())
        assert report["logs"][0]["cameras"] == want
        assert report["logs"][0]["messages"]["/cam_top/depth/image_raw"] == {"type": "sensor_msgs/msg/Image",
                                                                              "read": 60, "expected": 60}
        assert report["logs"][0]["unmapped_image_topics"] == {"/cam_top/depth/image_raw": "sensor_msgs/msg/Image"}


def test_raw_images_in_rgb8_and_bgr8_and_a_log_without_cameras_needs_a_flag(tmp_path, capsys):
    from franka_helpers import write_rig_bag

    bag = tmp_path / "raw"
    write_rig_bag(bag, cameras={"/wrist_camera/color/image_raw": (10, 120, 230), "/front/image_raw": (230, 120, 10)},
                  raw={"/wrist_camera/color/image_raw": "bgr8", "/front/image_raw": "rgb8"})
    run_franka(bag, tmp_path / "s", FrankaOptions(progress=False, cameras="auto", cache=False))
    r = DatasetReader(tmp_path / "s" / NAME)
    assert set(r.features.video_keys) == {"observation.images.primary", "observation.images.wrist"}
    assert np.abs(r.video_frames(0, "observation.images.wrist", [0])[0].reshape(-1, 3).mean(0) - (10, 120, 230)).max() < 12
    assert np.abs(r.video_frames(0, "observation.images.primary", [0])[0].reshape(-1, 3).mean(0) - (230, 120, 10)).max() < 12
    bare = tmp_path / "bare"
    write_rig_bag(bare, cameras={})
    assert main(["convert", "franka", str(bare), "--out", str(tmp_path / "s2")]) == 1
    assert _lines(capsys) == [f"lola-data: error: {bare}: no camera topic; pass --cameras none to convert it without "
                              "cameras"]
    assert main(["convert", "franka", str(bare), "--out", str(tmp_path / "s2"), "--cameras", "none", "--no-cache"]) == 0
    assert not DatasetReader(tmp_path / "s2" / NAME).features.video_keys


def test_undecodable_frames_are_counted_and_dropped_like_missing_ones(tmp_path, capsys):
    from franka_helpers import write_rig_bag

    bag = tmp_path / "bad_frames"
    write_rig_bag(bag, cameras={"/cam_wrist/image/compressed": (200, 200, 40)},
                  garbage={"/cam_wrist/image/compressed": range(20, 29)})  # 0.67-0.97 s: longer than the tolerance
    report = run_franka(bag, tmp_path / "s", FrankaOptions(progress=False, cameras="auto", cache=False))
    log = report["logs"][0]
    assert 0 < log["undecodable_frames"]["wrist"] <= 9 and log["dropped"]["camera:wrist stale"] > 0
    assert log["runs"] == 2  # the outage splits the log
    assert any("camera wrist:" in x and "did not decode" in x for x in _lines(capsys))
    r = DatasetReader(tmp_path / "s" / NAME)
    assert r.num_episodes == 2 and r.num_frames == log["frames"]


def test_arm_and_gripper_on_one_merged_topic_picked_by_name_in_a_sqlite3_bag(tmp_path):
    from franka_helpers import rig_joint_positions, write_rig_bag

    bag = tmp_path / "merged"
    write_rig_bag(bag, cameras={}, merged=True, sqlite=True)
    report = run_franka(bag, tmp_path / "s", FrankaOptions(progress=False, cameras="none", cache=False))
    assert report["logs"][0]["topics"] == {"arm": "/joint_states", "gripper": "/joint_states"}
    state = DatasetReader(tmp_path / "s" / NAME).frames(0, columns=["observation.state"])["observation.state"]
    t = np.arange(len(state)) / 20  # 30 Hz joints sampled as-of at 20 fps: frame k holds message floor(k * 1.5)
    seconds = np.floor(np.arange(len(state)) * 1.5 + 1e-9) / 30
    assert np.allclose(state[:, :7], rig_joint_positions(seconds), atol=1e-6) and len(t) > 30
    assert np.allclose(state[:, 7], 0.04 + 0.02 * np.sin(seconds), atol=1e-6)


def test_an_arm_with_six_joints_fails_up_front_and_leaves_no_staging(tmp_path, capsys):
    from franka_helpers import write_rig_bag

    bag = tmp_path / "six"
    write_rig_bag(bag, cameras={}, arm_names=[f"fr3_joint{j}" for j in range(1, 7)])
    assert main(["convert", "franka", str(bag), "--out", str(tmp_path / "s"), "--cameras", "none"]) == 1
    err = _lines(capsys)
    assert len(err) == 1 and "topic /franka/joint_states: message 0: arm joints fr3_joint1" in err[0]
    assert "(it has: fr3_joint1, fr3_joint2, fr3_joint3, fr3_joint4, fr3_joint5, fr3_joint6)" in err[0]
    assert not (tmp_path / "s" / NAME).exists() and not (tmp_path / "s" / ".staging").exists()
    (tmp_path / "map.yaml").write_text("arm_joints: [a, b, c]\n")
    assert main(["convert", "franka", str(bag), "--out", str(tmp_path / "s"), "--topics", str(tmp_path / "map.yaml")]) == 1
    assert _lines(capsys) == [f"lola-data: error: {tmp_path / 'map.yaml'}: arm_joints: a list of 7 joint names, "
                              "got ['a', 'b', 'c']"]


def test_skip_bad_converts_the_good_logs_and_reports_every_bad_one(tmp_path, capsys):
    from franka_helpers import write_rig_bag

    logs = tmp_path / "logs"
    logs.mkdir()
    write_rig_bag(logs / "good", cameras={}, seconds=1.0)
    write_rig_bag(logs / "six", cameras={}, arm_names=[f"fr3_joint{j}" for j in range(1, 7)], seconds=1.0)
    (logs / "junk.mcap").write_bytes(b"\x89MCAP0\r\n not really")
    assert main(["convert", "franka", str(logs), "--out", str(tmp_path / "s"), "--cameras", "none"]) == 1
    assert main(["convert", "franka", str(logs), "--out", str(tmp_path / "s"), "--cameras", "none", "--skip-bad",
                 "--no-cache"]) == 0
    skipped = [x for x in _lines(capsys) if x.startswith("lola-data: skipped")]
    assert len(skipped) == 2 and "junk.mcap" in skipped[0] and "six" in skipped[1]
    report = json.loads(sorted((tmp_path / "s" / ".reports").glob("convert-franka-*.json"))[-1].read_text())
    assert [Path(b["log"]).name for b in report["bad_logs"]] == ["junk.mcap", "six"]
    assert DatasetReader(tmp_path / "s" / NAME).num_episodes == 1


@pytest.mark.parametrize("sqlite", [False, True])
def test_a_bag_with_every_common_message_type_converts_and_lists_its_image_topics(tmp_path, sqlite):
    from franka_helpers import common_types, write_rig_bag

    from converters.franka.sources import open_log
    from teleop.mcap_out import typestore

    extra = common_types(typestore())
    assert len(extra) > 100
    bag = tmp_path / "many"
    write_rig_bag(bag, cameras={"/cam_wrist/image/compressed": (200, 200, 40)}, extra_types=extra, sqlite=sqlite)
    log = open_log(bag, lambda topic, msgtype: False)
    assert len(log.topics) == len(extra) + 3
    assert all(log.topics["/other/" + n.replace("/msg/", "/")].count == 2 for n in extra)
    (tmp_path / "map.yaml").write_text("cameras: {wrist: /cam_wrist/image/compressed}\n")
    report = run_franka(bag, tmp_path / "s", FrankaOptions(topics=tmp_path / "map.yaml", progress=False, cache=False))
    assert report["logs"][0]["unmapped_image_topics"] == {"/other/sensor_msgs/CompressedImage": "sensor_msgs/msg/CompressedImage",
                                                          "/other/sensor_msgs/Image": "sensor_msgs/msg/Image"}
    assert DatasetReader(tmp_path / "s" / NAME).num_frames == report["logs"][0]["frames"] > 30


def test_auto_view_names_for_realsense_and_usb_cam_topics():
    from converters.franka.cameras import auto_views, colour_cameras

    images = ["/camera/camera/color/image_raw", "/camera/camera/color/image_raw/compressed",
              "/camera/camera/depth/image_rect_raw", "/camera/camera/aligned_depth_to_color/image_raw",
              "/camera/camera/infra1/image_rect_raw", "/wrist_cam/image_raw/compressed", "/cam_left/image_raw/compressed",
              "/usb_cam_extra/image_raw"]
    cams = colour_cameras(images)
    assert cams == ["/camera/camera/color/image_raw/compressed", "/wrist_cam/image_raw/compressed",
                    "/cam_left/image_raw/compressed", "/usb_cam_extra/image_raw"]
    assert auto_views(cams) == {"primary": "/camera/camera/color/image_raw/compressed",
                                "secondary": "/cam_left/image_raw/compressed", "wrist": "/wrist_cam/image_raw/compressed",
                                "extra": "/usb_cam_extra/image_raw"}
    assert auto_views(["/cam_left/image", "/cam_right/image"]) == {"primary": "/cam_right/image",
                                                                     "secondary": "/cam_left/image"}


def test_a_camera_whose_frames_never_decode_writes_nothing_and_says_so(tmp_path, capsys):
    from franka_helpers import write_rig_bag

    bag = tmp_path / "dead_camera"
    write_rig_bag(bag, cameras={"/cam_wrist/image/compressed": (1, 2, 3)}, garbage={"/cam_wrist/image/compressed": range(60)})
    assert main(["convert", "franka", str(bag), "--out", str(tmp_path / "s"), "--cameras", "auto"]) == 1
    err = _lines(capsys)
    # frames at 0, 0.05, ..., 1.95 s (the arm's span); camera messages 0..58 (up to 1.933 s) are tried, 59 is after
    assert "lola-data: warning: dead_camera: camera wrist: 59 frame(s) did not decode (treated as missing)" in err
    assert err[-1] == (f"lola-data: error: {bag}: no frame has every stream fresh (dropped: camera:wrist missing 40); "
                       "nothing written")
    assert not (tmp_path / "s" / NAME).exists()


@pytest.mark.parametrize("sqlite,compression", [(False, "file"), (True, "message"), (False, "message")])
def test_zstd_compressed_rosbag2_bags_convert(tmp_path, sqlite, compression):
    from franka_helpers import write_rig_bag

    bag = tmp_path / "zstd"
    write_rig_bag(bag, cameras={"/cam_wrist/image/compressed": (200, 200, 40)}, sqlite=sqlite, compression=compression)
    meta = (bag / "metadata.yaml").read_text()
    assert f"compression_mode: {compression}" in meta.lower() and "compression_format: zstd" in meta
    report = run_franka(bag, tmp_path / "s", FrankaOptions(progress=False, cameras="auto", cache=False))
    r = DatasetReader(tmp_path / "s" / NAME)
    assert r.num_frames == report["logs"][0]["frames"] == 39 and not report["logs"][0]["dropped"]
    img = r.video_frames(0, "observation.images.wrist", [5])[0]
    assert np.abs(img.reshape(-1, 3).mean(0) - (200, 200, 40)).max() < 12


def test_an_old_sqlite3_bag_reads_with_the_default_typestore_and_names_a_custom_type_it_lacks(tmp_path, capsys):
    """rosbag2 before Iron stores no message definitions: standard types decode from the default
    ROS 2 typestore; a custom one (FrankaRobotState) is one line saying how to leave it out."""
    import sqlite3

    from franka_helpers import write_robot_state_bag

    bag = tmp_path / "old"
    write_robot_state_bag(bag, sqlite=True)
    name = "franka_msgs/msg/FrankaRobotState"
    with sqlite3.connect(next(bag.glob("*.db3"))) as db:  # no definitions, as before Iron
        db.execute("DELETE FROM message_definitions")
    assert main(["convert", "franka", str(bag), "--out", str(tmp_path / "s"), "--cameras", "none"]) == 1
    err = _lines(capsys)
    assert len(err) == 1 and f"topic /franka_robot_state_broadcaster/robot_state: type {name} is defined neither" in err[0]
    assert err[0].endswith("(the pose role is optional: `pose: []` in a --topics map leaves it out)")
    (tmp_path / "map.yaml").write_text("pose: []\n")
    assert main(["convert", "franka", str(bag), "--out", str(tmp_path / "s"), "--cameras", "none", "--no-cache",
                 "--topics", str(tmp_path / "map.yaml")]) == 0
    state = DatasetReader(tmp_path / "s" / NAME).frames(0, columns=["observation.state"])["observation.state"]
    assert np.allclose(state[:, :7], kin.Q_READY + 0.01 * np.arange(9)[:, None], atol=1e-6)  # via the default typestore
    assert np.allclose(state[:, 8:11], [kin.fk(kin.Q_READY + 0.01 * k)[:3, 3] for k in range(9)], atol=1e-6)  # FK


def test_mcap_schemas_without_definitions_decode_from_the_default_typestore(tmp_path):
    from mcap.writer import Writer

    from teleop import mcap_out as m

    path = tmp_path / "bare_schemas.mcap"
    js = "sensor_msgs/msg/JointState"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        sid = w.register_schema(name=js, encoding="ros2msg", data=b"")  # the name only
        arm = w.register_channel("/franka/joint_states", "cdr", sid)
        grip = w.register_channel("/franka_gripper/joint_states", "cdr", sid)
        for k in range(10):
            t = 10**18 + k * 50_000_000
            q = kin.Q_READY + 0.01 * k
            for ch, names, pos in ((arm, [f"fr3_joint{j}" for j in range(1, 8)], q),
                                   (grip, ["fr3_finger_joint1", "fr3_finger_joint2"], [0.015] * 2)):
                w.add_message(ch, log_time=t, publish_time=t,
                              data=bytes(m.typestore().serialize_cdr(m.joint_state(t, names, pos), js)))
        w.finish()
    run_franka(path, tmp_path / "s", FrankaOptions(progress=False, cameras="none", cache=False))
    state = DatasetReader(tmp_path / "s" / NAME).frames(0, columns=["observation.state"])["observation.state"]
    assert np.allclose(state[:, :7], kin.Q_READY + 0.01 * np.arange(9)[:, None], atol=1e-6)
    assert np.allclose(state[:, 7], 0.03)


@pytest.mark.parametrize("text,message", [
    ("arm: 5\n", "arm: a topic or a list of topics, got 5"),
    ("cameras: {Front.Cam: /x}\n", "cameras: a mapping of view name (lower case, digits, _) -> topic(s)"),
    ("cameras: {front: null}\n", "cameras.front: a topic or a list of topics, got None"),
    ("tolerance_s: {camera: fast}\n", "tolerance_s.camera: a number of seconds above 0, got 'fast'"),
    ("tolerance_s: {wrist: 0.1}\n", "tolerance_s: a mapping of arm, gripper, pose, camera -> seconds"),
    ("reference: joy\n", "reference: arm, gripper or pose, got 'joy'"),
    ("max_gap_s: 0\n", "max_gap_s: a number of seconds above 0, got 0"),
    ("- arm\n", "a topic map is a mapping of fields"),
    ("", "a topic map is a mapping of fields (see docs/teleop.md), got None"),
])
def test_a_bad_topic_map_is_one_line_naming_the_field(tmp_path, text, message):
    from converters.franka.topics import load_topic_map
    from lola_data.errors import LolaDataError

    (tmp_path / "map.yaml").write_text(text)
    with pytest.raises(LolaDataError) as exc:
        load_topic_map(tmp_path / "map.yaml")
    assert str(exc.value).startswith(f"{tmp_path / 'map.yaml'}: ") and message in str(exc.value)
