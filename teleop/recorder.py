"""`lola-data teleop record`: drive a robot from a Joy source through the Xbox mapping and write
one MCAP per episode.

Topics (franka_ros2 names where franka_ros2 has one, so the converter's defaults fit both):

| topic | type | rate |
|---|---|---|
| /franka/joint_states | sensor_msgs/JointState (fr3_joint1..7) | 20 Hz |
| /franka_gripper/joint_states | sensor_msgs/JointState (fr3_finger_joint1/2 = width / 2) | 20 Hz |
| /franka_robot_state_broadcaster/current_pose | geometry_msgs/PoseStamped (TCP in the base frame) | 20 Hz |
| /cameras/{right,left,top,wrist}/image_raw/compressed | sensor_msgs/CompressedImage (JPEG) | 30 Hz each |
| /joy | sensor_msgs/Joy (raw, the driver's layout) | 20 Hz |
| /teleop/command | geometry_msgs/TwistStamped (commanded EE velocity) | 20 Hz |
| /teleop/gripper_command | sensor_msgs/JointState (commanded width) | 20 Hz |

Metadata records: `episode` (instruction, sub-task names, robot, cameras, controller profile,
mapping config) written first, so a truncated file still has it; `subtask_marks` (the operator's
marks, seconds from the start) written at the end. The file is written as `<out>.partial` and
renamed when complete.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict
from pathlib import Path

import cv2

from teleop import kinematics as kin
from teleop import mcap_out as m
from teleop.inputs import JoySource
from teleop.mapping import TeleopConfig, XboxMapper, apply
from teleop.robot import CAMERAS, Robot

ARM_NAMES = [f"fr3_joint{i}" for i in range(1, 8)]
FINGER_NAMES = ["fr3_finger_joint1", "fr3_finger_joint2"]


def record(robot: Robot, source: JoySource, out: str | Path, instruction: str, *, seconds: float = 10.0,
           subtasks: list[str] | None = None, cfg: TeleopConfig | None = None, rate: float = 20.0,
           camera_rate: float = 30.0, start_ns: int | None = None) -> dict:
    cfg = cfg or TeleopConfig(profile=source.profile)
    out = Path(out)
    partial = out.with_name(out.name + ".partial")
    t0 = time.time_ns() if start_ns is None else start_ns
    w = m.Ros2Mcap(partial)
    w.metadata("episode", {"instruction": instruction, "subtasks": json.dumps(subtasks or []),
                           "robot": "FR3 (simulated)" if type(robot).__name__ == "SimFranka" else type(robot).__name__,
                           "cameras": json.dumps({"right": "primary", "left": "secondary", "top": "top",
                                                  "wrist": "wrist"}),
                           "controller_profile": cfg.profile, "mapping": json.dumps(asdict(cfg)),
                           "proprio_rate_hz": rate, "camera_rate_hz": camera_rate})
    mapper = XboxMapper(cfg)
    target = robot.read_state().ee_pose
    ticks = sorted({(k / rate, "control") for k in range(int(math.ceil(seconds * rate)))} |
                   {(k / camera_rate, "camera") for k in range(int(math.ceil(seconds * camera_rate)))})
    marks, now, steps, frames = [], 0.0, 0, 0
    for t, kind in ticks:
        robot.advance(t - now)
        now = t
        stamp = t0 + int(round(t * 1e9))
        if kind == "camera":
            for cam in CAMERAS:
                _, img = robot.grab(cam)
                jpeg = cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 92])[1]
                w.write(f"/cameras/{cam}/image_raw/compressed", "sensor_msgs/msg/CompressedImage",
                        m.compressed_image(stamp, jpeg.tobytes(), cam), stamp)
            frames += 1
            continue
        raw = source.read(t)
        if raw is None:
            break
        axes, buttons = raw
        cmd = mapper.step(axes, buttons, 1 / rate)
        target = apply(target, cmd.delta, cfg)
        robot.send(target, cmd.gripper_open)
        s = robot.read_state()
        w.write("/joy", "sensor_msgs/msg/Joy", m.joy(stamp, axes, buttons), stamp)
        w.write("/teleop/command", "geometry_msgs/msg/TwistStamped",
                m.twist_stamped(stamp, cmd.delta[:3] * rate, cmd.delta[3:] * rate), stamp)
        w.write("/teleop/gripper_command", "sensor_msgs/msg/JointState",
                m.joint_state(stamp, ["gripper_width"], [0.08 if cmd.gripper_open else 0.0]), stamp)
        w.write("/franka/joint_states", "sensor_msgs/msg/JointState", m.joint_state(stamp, ARM_NAMES, s.joints), stamp)
        w.write("/franka_gripper/joint_states", "sensor_msgs/msg/JointState",
                m.joint_state(stamp, FINGER_NAMES, [s.gripper_width / 2] * 2), stamp)
        w.write("/franka_robot_state_broadcaster/current_pose", "geometry_msgs/msg/PoseStamped",
                m.pose_stamped(stamp, s.ee_pose[:3, 3], kin.matrix_quat(s.ee_pose[:3, :3])), stamp)
        steps += 1
        if cmd.subtask_mark:
            marks.append(round(t, 6))
        if cmd.end_episode:
            break
    w.metadata("subtask_marks", {"marks_s": json.dumps(marks)})
    w.close()
    os.replace(partial, out)
    return {"out": str(out), "control_steps": steps, "camera_frames": frames, "seconds": round(now, 3),
            "subtask_marks": marks}
