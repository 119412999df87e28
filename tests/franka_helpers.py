"""Franka logs for the converter tests: sim recordings, and rosbag2 bags written by rosbags'
own writer with franka_ros2 topic names at jittered rates."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from teleop import kinematics as kin
from teleop import mcap_out as m
from teleop.inputs import ScriptedInput
from teleop.recorder import record
from teleop.sim import SimFranka

SCRIPT = [{"seconds": 0.8, "left_y": 0.8}, {"seconds": 0.15, "buttons": ["a"]}, {"seconds": 0.4, "right_trigger": 1.0},
          {"seconds": 0.1, "buttons": ["x"]}, {"seconds": 0.6, "left_x": -0.7, "buttons": ["lb"]}, {"seconds": 0.3}]


def record_scripted(path: Path, start_ns: int = 1_700_000_000_000_000_000) -> dict:
    return record(SimFranka(height=96, width=128), ScriptedInput(steps=SCRIPT), path, "put the block in the bowl",
                  seconds=10, subtasks=["reach the block", "carry it over"], start_ns=start_ns)


def _jpeg(i: int) -> bytes:
    img = np.full((48, 64, 3), (i * 7) % 256, np.uint8)
    return cv2.imencode(".jpg", img)[1].tobytes()


def write_franka_bag(path: Path, seed: int = 0, *, jump_at_s: float | None = 2.0, jump_s: float = 5.0,
                     camera_gap: tuple[float, float] | None = (1.0, 1.3), seconds: float = 4.0) -> dict:
    """A rosbag2 (MCAP) folder: arm 100 Hz, gripper 15 Hz, pose 100 Hz, one camera 30 Hz, all
    with jittered stamps; a camera outage; optionally a forward clock jump. Returns every
    topic's stamps (ns) in recording order, for the test's own expected counts."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = m.typestore()
    rng = np.random.default_rng(seed)
    start = 1_700_000_000_000_000_000
    rates = {"/franka/joint_states": 100, "/franka_gripper/joint_states": 15,
             "/franka_robot_state_broadcaster/current_pose": 100, "/camera/color/image_raw/compressed": 30}
    events = []
    for topic, hz in rates.items():
        n = int(seconds * hz)
        t = np.arange(n) / hz + rng.uniform(-0.002, 0.002, n)  # jitter
        for i, ti in enumerate(t):
            if topic.startswith("/camera") and camera_gap and camera_gap[0] <= ti < camera_gap[1]:
                continue  # dropped camera frames
            events.append((max(ti, 0.0), topic, i))
    events.sort()
    stamps: dict[str, list[int]] = {t: [] for t in rates}
    types = {"/franka/joint_states": "sensor_msgs/msg/JointState", "/franka_gripper/joint_states": "sensor_msgs/msg/JointState",
             "/franka_robot_state_broadcaster/current_pose": "geometry_msgs/msg/PoseStamped",
             "/camera/color/image_raw/compressed": "sensor_msgs/msg/CompressedImage"}
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {t: w.add_connection(t, types[t], typestore=ts) for t in rates}
        for ti, topic, i in events:
            t_ns = start + int(round(ti * 1e9)) + (int(jump_s * 1e9) if jump_at_s is not None and ti >= jump_at_s else 0)
            q = kin.Q_READY + 0.05 * np.sin(ti + np.arange(7))
            if topic == "/franka/joint_states":
                msg = m.joint_state(t_ns, [f"fr3_joint{j}" for j in range(1, 8)], q)
            elif topic == "/franka_gripper/joint_states":
                msg = m.joint_state(t_ns, ["fr3_finger_joint1", "fr3_finger_joint2"], [0.02 + 0.01 * np.sin(ti)] * 2)
            elif topic.endswith("current_pose"):
                tcp = kin.fk(q)
                msg = m.pose_stamped(t_ns, tcp[:3, 3], kin.matrix_quat(tcp[:3, :3]))
            else:
                msg = m.compressed_image(t_ns, _jpeg(i), "camera")
            w.write(conns[topic], t_ns, ts.serialize_cdr(msg, types[topic]))
            stamps[topic].append(t_ns)
    return stamps


TOPIC_MAP = """cameras:
  primary: /camera/color/image_raw/compressed
"""


RIG_CAMERAS = {"/cam_right/image/compressed": (200, 40, 40), "/cam_left/image/compressed": (40, 200, 40),
               "/cam_top/image/compressed": (40, 40, 200), "/cam_wrist/image/compressed": (200, 200, 40)}


def _raw_image(ts, t_ns: int, rgb: tuple[int, int, int], encoding: str):
    img = np.zeros((48, 64, 3), np.uint8) + np.array(rgb, np.uint8)
    if encoding == "bgr8":
        img = img[..., ::-1]
    return ts.types["sensor_msgs/msg/Image"](header=m.header(t_ns, "cam"), height=48, width=64, encoding=encoding,
                                             is_bigendian=0, step=64 * 3, data=np.ascontiguousarray(img).reshape(-1))


def _depth_image(ts, t_ns: int):
    return ts.types["sensor_msgs/msg/Image"](header=m.header(t_ns, "depth"), height=4, width=4, encoding="16UC1",
                                             is_bigendian=0, step=8, data=np.zeros(32, np.uint8))


_NUMPY = {"bool": np.bool_, "int8": np.int8, "uint8": np.uint8, "byte": np.uint8, "char": np.uint8, "int16": np.int16,
          "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32, "int64": np.int64, "uint64": np.uint64,
          "float32": np.float32, "float64": np.float64}
COMMON_PACKAGES = ("std_msgs", "geometry_msgs", "sensor_msgs", "nav_msgs", "tf2_msgs", "diagnostic_msgs",
                   "visualization_msgs", "trajectory_msgs", "shape_msgs", "stereo_msgs", "actionlib_msgs")


def common_types(ts) -> list[str]:
    return sorted(n for n in ts.types if n.split("/")[0] in COMMON_PACKAGES and "/msg/" in n)


def default_message(ts, name: str):
    """A message of any typestore type with every field at its zero value (walking the field
    definitions: base types, nested types, fixed arrays, sequences)."""
    def value(desc):
        kind, detail = desc  # 1 base, 2 nested type, 3 fixed array, 4 sequence
        if kind == 1:
            return "" if detail[0] == "string" else False if detail[0] == "bool" else 0.0 if "float" in detail[0] else 0
        if kind == 2:
            return default_message(ts, detail)
        sub, n = detail
        if sub[0] == 1 and sub[1][0] in _NUMPY:
            return np.zeros(n if kind == 3 else 0, _NUMPY[sub[1][0]])
        return [value(sub) for _ in range(n)] if kind == 3 else []
    return ts.types[name](**{f: value(d) for f, d in ts.fielddefs[name][1]})


def write_rig_bag(path: Path, *, cameras: dict[str, tuple[int, int, int]] | None = None,
                  raw: dict[str, str] | None = None, garbage: dict[str, range] | None = None, merged: bool = False,
                  arm_names: list[str] | None = None, depth: bool = False, seconds: float = 2.0,
                  sqlite: bool = False, extra_types: list[str] = (), compression: str | None = None) -> None:
    """A franka_ros2-style rosbag2 bag written by rosbags: arm at 100 Hz (or one merged
    /joint_states at 30 Hz carrying arm and fingers, in shuffled order), the gripper at 15 Hz,
    cameras at 30 Hz (flat-colour JPEGs; `raw` topics as sensor_msgs/Image in the given
    encoding; `garbage` message indices carry bytes that are no image); `extra_types`: a topic
    `/other/<pkg>/<Type>` per type with 2 zero-valued messages; `compression`: rosbag2's zstd
    compression mode, `file` or `message`."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = m.typestore()
    cameras = RIG_CAMERAS if cameras is None else cameras
    raw, garbage = raw or {}, garbage or {}
    arm_names = arm_names or [f"fr3_joint{j}" for j in range(1, 8)]
    fingers = ["fr3_finger_joint1", "fr3_finger_joint2"]
    start = 1_700_000_000_000_000_000
    types = {"/franka/joint_states": "sensor_msgs/msg/JointState", "/joint_states": "sensor_msgs/msg/JointState",
             "/franka_gripper/joint_states": "sensor_msgs/msg/JointState", "/cam_top/depth/image_raw": "sensor_msgs/msg/Image"}
    rates = {"/joint_states": 30} if merged else {"/franka/joint_states": 100, "/franka_gripper/joint_states": 15}
    for topic in cameras:
        types[topic], rates[topic] = ("sensor_msgs/msg/Image" if topic in raw else "sensor_msgs/msg/CompressedImage"), 30
    if depth:
        rates["/cam_top/depth/image_raw"] = 30
    for name in extra_types:
        topic = "/other/" + name.replace("/msg/", "/")
        types[topic], rates[topic] = name, 2 / seconds
    events = sorted((i / hz, topic, i) for topic, hz in rates.items() for i in range(int(round(seconds * hz))))
    w = Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3 if sqlite else StoragePlugin.MCAP)
    if compression:
        from rosbags.rosbag2 import CompressionFormat, CompressionMode

        w.set_compression(CompressionMode[compression.upper()], CompressionFormat.ZSTD)
    with w:
        conns = {t: w.add_connection(t, types[t], typestore=ts) for t in rates}
        for ti, topic, i in events:
            t_ns = start + int(round(ti * 1e9))
            q = kin.Q_READY[:len(arm_names)] + 0.05 * np.sin(ti + np.arange(len(arm_names)))
            width = 0.04 + 0.02 * np.sin(ti)
            if topic == "/joint_states":
                names, pos = arm_names + fingers, list(q) + [width / 2] * 2
                order = [3, 8, 0, 5, 1, 7, 2, 6, 4][:len(names)]
                msg = m.joint_state(t_ns, [names[k] for k in order], [pos[k] for k in order])
            elif topic == "/franka/joint_states":
                msg = m.joint_state(t_ns, arm_names, q)
            elif topic == "/franka_gripper/joint_states":
                msg = m.joint_state(t_ns, fingers, [width / 2] * 2)
            elif topic.startswith("/other/"):
                msg = default_message(ts, types[topic])
            elif topic.endswith("depth/image_raw"):
                msg = _depth_image(ts, t_ns)
            elif topic in raw:
                msg = _raw_image(ts, t_ns, cameras[topic], raw[topic])
            else:
                img = np.zeros((48, 64, 3), np.uint8) + np.array(cameras[topic][::-1], np.uint8)  # BGR for OpenCV
                data = b"not a jpeg" if i in garbage.get(topic, ()) else cv2.imencode(".jpg", img)[1].tobytes()
                msg = m.compressed_image(t_ns, data, "cam")
            w.write(conns[topic], t_ns, ts.serialize_cdr(msg, types[topic]))


def rig_joint_positions(seconds_at: np.ndarray, dof: int = 7) -> np.ndarray:
    return kin.Q_READY[None, :dof] + 0.05 * np.sin(seconds_at[:, None] + np.arange(dof)[None])


def write_robot_state_bag(path: Path, *, sqlite: bool = False, pose_offset=(0.0, 0.0, 0.0)) -> None:
    """10 ticks at 20 Hz of arm, fingers and franka_ros2's FrankaRobotState (a definition reduced
    to the fields the converter reads: header, o_t_ee = the TCP pose + `pose_offset`)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import get_types_from_msg

    ts = m.typestore()
    name = "franka_msgs/msg/FrankaRobotState"
    if name not in ts.types:
        ts.register(get_types_from_msg("std_msgs/Header header\ngeometry_msgs/PoseStamped o_t_ee\n", name))
    js = "sensor_msgs/msg/JointState"
    storage = StoragePlugin.SQLITE3 if sqlite else StoragePlugin.MCAP
    with Writer(path, version=8 if sqlite else 9, storage_plugin=storage) as w:
        arm = w.add_connection("/franka/joint_states", js, typestore=ts)
        grip = w.add_connection("/franka_gripper/joint_states", js, typestore=ts)
        rs = w.add_connection("/franka_robot_state_broadcaster/robot_state", name, typestore=ts)
        for k in range(10):
            t = 10**18 + k * 50_000_000
            q = kin.Q_READY + 0.01 * k
            tcp = kin.fk(q)
            w.write(arm, t, ts.serialize_cdr(m.joint_state(t, [f"fr3_joint{j}" for j in range(1, 8)], q), js))
            w.write(grip, t, ts.serialize_cdr(m.joint_state(t, ["fr3_finger_joint1", "fr3_finger_joint2"], [0.01] * 2),
                                              js))
            state = ts.types[name](header=m.header(t), o_t_ee=m.pose_stamped(t, tcp[:3, 3] + np.asarray(pose_offset),
                                                                              kin.matrix_quat(tcp[:3, :3])))
            w.write(rs, t, ts.serialize_cdr(state, name))


def write_chatter_bag(path: Path) -> None:
    """A rosbag2 folder (MCAP storage) with one /chatter String topic and no Franka topic at all."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from teleop.mcap_out import typestore

    ts = typestore()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/chatter", "std_msgs/msg/String", typestore=ts)
        for i in range(5):
            w.write(c, i * 10**8, ts.serialize_cdr(ts.types["std_msgs/msg/String"](data=f"hi {i}"), "std_msgs/msg/String"))
