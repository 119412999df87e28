"""Which topics carry what, and how fresh each must be, as data (override with --topics map.yaml).

Defaults fit both our recorder (teleop/recorder.py) and franka_ros2 (`/franka/joint_states`,
`/franka_gripper/joint_states` at 15 Hz, the robot-state broadcaster's `current_pose`). Each role
lists candidate topics; the first present in a file is used; several roles may name one topic
(`/joint_states` merging arm and fingers). Joints are picked by name: `arm_joints` (the FR3's
seven) and `gripper_joints` (the fingers, each half the opening width); the defaults accept
franka_ros2's `fr3_*` and franka_ros's `panda_*` names.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from lola_data.errors import LolaDataError


FR3_ARM = tuple(f"fr3_joint{i}" for i in range(1, 8))
PANDA_ARM = tuple(f"panda_joint{i}" for i in range(1, 8))
FR3_FINGERS = ("fr3_finger_joint1", "fr3_finger_joint2")
PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")
ARM_DOF = 7  # the state's joint_1..7
VIEW = re.compile(r"[a-z][a-z0-9_]*")  # observation.images.<view>


@dataclass(frozen=True)
class TopicMap:
    arm: tuple[str, ...] = ("/franka/joint_states", "/joint_states")
    gripper: tuple[str, ...] = ("/franka_gripper/joint_states", "/joint_states")  # /joint_states: merged
    pose: tuple[str, ...] = ("/franka_robot_state_broadcaster/current_pose",  # PoseStamped
                             "/franka_robot_state_broadcaster/robot_state")  # FrankaRobotState.o_t_ee
    # pose is optional: without it the TCP pose is FK of the joints
    cameras: dict[str, tuple[str, ...]] = field(default_factory=lambda: {
        "primary": ("/cameras/right/image_raw/compressed",),
        "secondary": ("/cameras/left/image_raw/compressed",),
        "top": ("/cameras/top/image_raw/compressed",),
        "wrist": ("/cameras/wrist/image_raw/compressed",)})
    joy: tuple[str, ...] = ("/joy",)
    arm_joints: tuple[tuple[str, ...], ...] = (FR3_ARM, PANDA_ARM)  # candidate name lists, first match wins
    gripper_joints: tuple[tuple[str, ...], ...] = (FR3_FINGERS, PANDA_FINGERS)
    explicit_cameras: bool = False  # the user's map names the cameras: each must match a topic
    reference: str = "arm"  # the stream whose clock drives the frames
    tolerance_s: dict[str, float] = field(default_factory=lambda: {
        "arm": 0.1, "gripper": 0.1, "pose": 0.1, "camera": 0.05})  # gripper at 15 Hz: hold-last <= 100 ms
    max_gap_s: float = 1.0  # a reference clock step backwards, or forwards by more, is a clock jump

    def roles(self) -> dict[str, tuple[str, ...]]:
        out = {"arm": self.arm, "gripper": self.gripper, "pose": self.pose, "joy": self.joy}
        out.update({f"camera:{k}": v for k, v in self.cameras.items()})
        return out

    def tolerance(self, role: str) -> float:
        return self.tolerance_s["camera" if role.startswith("camera:") else role]


def load_topic_map(path: str | Path | None) -> TopicMap:
    if path is None:
        return TopicMap()
    try:
        doc = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise LolaDataError(f"{path}: cannot read the topic map ({exc})") from exc
    if not isinstance(doc, dict):
        raise LolaDataError(f"{path}: a topic map is a mapping of fields (see docs/teleop.md), got {doc!r}")
    base = TopicMap()
    known = {"arm", "gripper", "pose", "cameras", "joy", "reference", "tolerance_s", "max_gap_s", "arm_joints",
             "gripper_joints"}
    bad = set(doc) - known
    if bad:
        raise LolaDataError(f"{path}: unknown field(s) {', '.join(sorted(bad))} (known: {', '.join(sorted(known))})")

    def topics(name: str, v) -> tuple[str, ...]:
        if isinstance(v, str):
            return (v,)
        if isinstance(v, list) and all(isinstance(t, str) for t in v):
            return tuple(v)
        raise LolaDataError(f"{path}: {name}: a topic or a list of topics, got {v!r}")

    def number(name: str, v) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            raise LolaDataError(f"{path}: {name}: a number of seconds above 0, got {v!r}")
        return float(v)

    kw: dict = {k: topics(k, doc[k]) for k in ("arm", "gripper", "pose", "joy") if k in doc}
    if "cameras" in doc:
        if not isinstance(doc["cameras"], dict) or not all(isinstance(v, str) and VIEW.fullmatch(v)
                                                           for v in doc["cameras"]):
            raise LolaDataError(f"{path}: cameras: a mapping of view name (lower case, digits, _) -> topic(s), "
                                f"got {doc['cameras']!r}")
        kw["cameras"] = {view: topics(f"cameras.{view}", t) for view, t in doc["cameras"].items()}
        kw["explicit_cameras"] = True
    for k, counts in (("arm_joints", (ARM_DOF,)), ("gripper_joints", (1, 2))):
        if k in doc:
            names = doc[k]
            if not isinstance(names, list) or len(names) not in counts or not all(isinstance(n, str) for n in names):
                want = " or ".join(map(str, counts))
                raise LolaDataError(f"{path}: {k}: a list of {want} joint names, got {names!r}")
            kw[k] = (tuple(names),)
    if "tolerance_s" in doc:
        tol = doc["tolerance_s"]
        if not isinstance(tol, dict) or set(tol) - set(base.tolerance_s):
            raise LolaDataError(f"{path}: tolerance_s: a mapping of {', '.join(base.tolerance_s)} -> seconds, "
                                f"got {tol!r}")
        kw["tolerance_s"] = {**base.tolerance_s, **{k: number(f"tolerance_s.{k}", v) for k, v in tol.items()}}
    if "reference" in doc:
        if doc["reference"] not in ("arm", "gripper", "pose"):
            raise LolaDataError(f"{path}: reference: arm, gripper or pose, got {doc['reference']!r}")
        kw["reference"] = doc["reference"]
    if "max_gap_s" in doc:
        kw["max_gap_s"] = number("max_gap_s", doc["max_gap_s"])
    return TopicMap(**{**base.__dict__, **kw})
