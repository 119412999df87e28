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
