"""`lola-data teleop record`: drive a robot from a Joy source through the Xbox mapping and write
one MCAP per episode.

Three clocks, as in the paper's teleop system: the control loop (read the Joy, map, limit,
command the TCP target: the robot's IK step) at `control_rate` (up to 50 Hz), the proprio
recording at `record_rate` (20 Hz), the cameras at `camera_rate` (20 Hz: the paper records
synchronized video at 20 Hz, so on the robot's clock every camera frame shares its stamp with a
proprio record and `convert franka --fps 20` takes frames as they were, never resampled; a camera
rate apart from the record rate gives frames the converter picks as-of). The times each control
and recording step ran (the robot's clock; the wall clock with `realtime`, where the cameras
run on a thread of their own) and how long each
control step's work took give the achieved rates, jitter and overruns, written to the `timing`
metadata record and returned.

Topics (franka_ros2 names where franka_ros2 has one, so the converter's defaults fit both):

| topic | type | rate |
|---|---|---|
| /franka/joint_states | sensor_msgs/JointState (fr3_joint1..7) | 20 Hz |
| /franka_gripper/joint_states | sensor_msgs/JointState (fr3_finger_joint1/2 = width / 2) | 20 Hz |
| /franka_robot_state_broadcaster/current_pose | geometry_msgs/PoseStamped (TCP in the base frame) | 20 Hz |
| /cameras/{right,left,top,wrist}/image_raw/compressed | sensor_msgs/CompressedImage (JPEG) | 20 Hz each |
| /joy | sensor_msgs/Joy (raw, the driver's layout) | control rate |
| /teleop/command | geometry_msgs/TwistStamped (commanded EE velocity) | control rate |
| /teleop/gripper_command | sensor_msgs/JointState (commanded width) | control rate |

Metadata records: `episode` (instruction, sub-task names, robot, cameras, controller profile,
mapping config, the three rates) written first, so a truncated file still has it;
`subtask_marks` (the operator's marks, seconds from the start) and `timing` written at the end. The file is written as `<out>.partial` and
renamed when complete.
"""

from __future__ import annotations

import json
import math
import os
import threading
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2

from lola_data.errors import LolaDataError
from teleop import kinematics as kin
from teleop import mcap_out as m
from teleop.inputs import JoySource
from teleop.mapping import TeleopConfig, XboxMapper, apply
from teleop.robot import CAMERAS, Robot
from teleop.timing import compute_stats, loop_stats

ARM_NAMES = [f"fr3_joint{i}" for i in range(1, 8)]
FINGER_NAMES = ["fr3_finger_joint1", "fr3_finger_joint2"]
MAX_CONTROL_HZ = 50.0  # the paper's teleop system controls the arm at up to 50 Hz


@dataclass(frozen=True)
class Rates:
    control: float = 50.0  # Hz: Joy -> mapping -> limits -> IK step -> command
    record: float = 20.0  # Hz: proprio topics
    camera: float = 20.0  # Hz: each camera; the record rate, so frames and proprio share stamps

    def check(self) -> None:
        if not 0 < self.control <= MAX_CONTROL_HZ:
            raise LolaDataError(f"control rate {self.control} Hz: must be above 0 and at most {MAX_CONTROL_HZ:g} Hz")
        for name, hz in (("record", self.record), ("camera", self.camera)):
            if not hz > 0:
                raise LolaDataError(f"{name} rate {hz} Hz: must be above 0")


def _schedule(seconds: float, rates: Rates, cameras: bool) -> list[tuple[float, int, str]]:
    """(time, order at equal times, kind): at one instant the command goes first, then the record."""
    loops = [("control", rates.control), ("record", rates.record)] + ([("camera", rates.camera)] if cameras else [])
    ticks = set()
    for order, (kind, hz) in enumerate(loops):
        ticks |= {(k / hz, order, kind) for k in range(int(math.ceil(seconds * hz - 1e-9)))}
    return sorted(ticks)


def _write_cameras(w: m.Ros2Mcap, robot: Robot, stamp: int) -> None:
    for cam in CAMERAS:
        _, img = robot.grab(cam)
        jpeg = cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 92])[1]
        w.write(f"/cameras/{cam}/image_raw/compressed", "sensor_msgs/msg/CompressedImage",
                m.compressed_image(stamp, jpeg.tobytes(), cam), stamp)


TOPICS = {"/franka/joint_states": "sensor_msgs/msg/JointState",
          "/franka_gripper/joint_states": "sensor_msgs/msg/JointState",
          "/franka_robot_state_broadcaster/current_pose": "geometry_msgs/msg/PoseStamped",
          "/joy": "sensor_msgs/msg/Joy", "/teleop/command": "geometry_msgs/msg/TwistStamped",
          "/teleop/gripper_command": "sensor_msgs/msg/JointState",
          **{f"/cameras/{cam}/image_raw/compressed": "sensor_msgs/msg/CompressedImage" for cam in CAMERAS}}


def _warm_up(w: m.Ros2Mcap, robot: Robot) -> None:
    """Before the wall clock starts: register every channel, build each type's serializer and
    render and encode each camera once, so the first ticks do not pay for them."""
    s = robot.read_state()
    samples = {"sensor_msgs/msg/JointState": m.joint_state(0, ARM_NAMES, s.joints),
               "geometry_msgs/msg/PoseStamped": m.pose_stamped(0, s.ee_pose[:3, 3], kin.matrix_quat(s.ee_pose[:3, :3])),
               "sensor_msgs/msg/Joy": m.joy(0, [0.0], [0]),
               "geometry_msgs/msg/TwistStamped": m.twist_stamped(0, [0] * 3, [0] * 3),
               "sensor_msgs/msg/CompressedImage": m.compressed_image(0, b"", "warm-up")}
    for topic, msgtype in TOPICS.items():
        w.register(topic, msgtype)
    for msgtype, msg in samples.items():
        m.typestore().serialize_cdr(msg, msgtype)
    for cam in CAMERAS:
        cv2.imencode(".jpg", robot.grab(cam)[1])


class CameraThread(threading.Thread):
    """In wall-clock time the cameras run on a thread of their own, as camera drivers run beside a
    robot's control loop, so rendering and encoding never hold up a command."""

    def __init__(self, w: m.Ros2Mcap, robot: Robot, hz: float, t0_ns: int, wall0: float):
        super().__init__(daemon=True)
        self.w, self.robot, self.hz, self.t0_ns, self.wall0 = w, robot, hz, t0_ns, wall0
        self.done = threading.Event()
        self.frames = 0
        self.error: BaseException | None = None

    def run(self) -> None:
        while not self.done.wait(max(0.0, self.wall0 + self.frames / self.hz - time.perf_counter())):
            try:
                _write_cameras(self.w, self.robot, self.t0_ns + int((time.perf_counter() - self.wall0) * 1e9))
            except BaseException as exc:  # handed to the recording thread, which raises it
                self.error = exc
                return
            self.frames += 1

    def finish(self) -> int:
        self.done.set()
        self.join()
        if self.error is not None:
            raise self.error
        return self.frames


def record(robot: Robot, source: JoySource, out: str | Path, instruction: str, *, seconds: float = 10.0,
           subtasks: list[str] | None = None, cfg: TeleopConfig | None = None, rates: Rates = Rates(),
           start_ns: int | None = None, realtime: bool = False) -> dict:
    rates.check()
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
                           "control_rate_hz": rates.control, "proprio_rate_hz": rates.record,
                           "camera_rate_hz": rates.camera})
    mapper = XboxMapper(cfg)
    target = robot.read_state().ee_pose
    marks, now, steps, records, frames = [], 0.0, 0, 0, 0
    ran: dict[str, list[float]] = {"control": [], "record": []}
    work: list[float] = []
    if realtime:
        _warm_up(w, robot)
    wall0 = time.perf_counter()
    cameras = CameraThread(w, robot, rates.camera, t0, wall0) if realtime else None
    if cameras:
        cameras.start()
    try:
        for t, _, kind in _schedule(seconds, rates, cameras=not realtime):
            robot.advance(t - now)
            now = t
            if realtime:  # pace the loop in wall-clock time, as a real robot's clock does
                time.sleep(max(0.0, wall0 + t - time.perf_counter()))
            stamp = t0 + int(round(t * 1e9))
            if kind == "camera":
                _write_cameras(w, robot, stamp)
                frames += 1
                continue
            clock = time.perf_counter() - wall0 if realtime else robot.read_state().stamp_ns / 1e9
            if kind == "record":
                ran["record"].append(clock)
                s = robot.read_state()
                w.write("/franka/joint_states", "sensor_msgs/msg/JointState", m.joint_state(stamp, ARM_NAMES, s.joints),
                        stamp)
                w.write("/franka_gripper/joint_states", "sensor_msgs/msg/JointState",
                        m.joint_state(stamp, FINGER_NAMES, [s.gripper_width / 2] * 2), stamp)
                w.write("/franka_robot_state_broadcaster/current_pose", "geometry_msgs/msg/PoseStamped",
                        m.pose_stamped(stamp, s.ee_pose[:3, 3], kin.matrix_quat(s.ee_pose[:3, :3])), stamp)
                records += 1
                continue
            raw = source.read(t)
            if raw is None:
                break
            ran["control"].append(clock)
            axes, buttons = raw
            began = time.perf_counter()
            cmd = mapper.step(axes, buttons, 1 / rates.control)
            target = apply(target, cmd.delta, cfg)
            robot.send(target, cmd.gripper_open)
            work.append(time.perf_counter() - began)
            w.write("/joy", "sensor_msgs/msg/Joy", m.joy(stamp, axes, buttons), stamp)
            w.write("/teleop/command", "geometry_msgs/msg/TwistStamped",
                    m.twist_stamped(stamp, cmd.delta[:3] * rates.control, cmd.delta[3:] * rates.control), stamp)
            w.write("/teleop/gripper_command", "sensor_msgs/msg/JointState",
                    m.joint_state(stamp, ["gripper_width"], [0.08 if cmd.gripper_open else 0.0]), stamp)
            steps += 1
            if cmd.subtask_mark:
                marks.append(round(t, 6))
            if cmd.end_episode:
                break
    finally:  # the camera thread stops with the loop, however it ends
        if cameras:
            cameras.done.set()
    if cameras:
        frames = cameras.finish()
    timing = {"clock": "wall" if realtime else "robot", "control": loop_stats(ran["control"], rates.control),
              "record": loop_stats(ran["record"], rates.record),
              "control_step_compute": compute_stats(work, 1 / rates.control)}
    w.metadata("subtask_marks", {"marks_s": json.dumps(marks)})
    w.metadata("timing", {"timing": json.dumps(timing)})
    w.close()
    os.replace(partial, out)
    return {"out": str(out), "control_steps": steps, "record_steps": records, "camera_frames": frames,
            "seconds": round(now, 3), "subtask_marks": marks, "timing": timing}
