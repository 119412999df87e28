"""Which topics carry what, and how fresh each must be, as data (override with --topics map.yaml).

Defaults fit both our recorder (teleop/recorder.py) and franka_ros2 (`/franka/joint_states`,
`/franka_gripper/joint_states` at 15 Hz, the robot-state broadcaster's `current_pose`). Each role
lists candidate topics; the first present in a file is used.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml

from lola_data.errors import LolaDataError


@dataclass(frozen=True)
class TopicMap:
    arm: tuple[str, ...] = ("/franka/joint_states", "/joint_states")
    gripper: tuple[str, ...] = ("/franka_gripper/joint_states",)
    pose: tuple[str, ...] = ("/franka_robot_state_broadcaster/current_pose",  # PoseStamped
                             "/franka_robot_state_broadcaster/robot_state")  # FrankaRobotState.o_t_ee
    # pose is optional: without it the TCP pose is FK of the joints
    cameras: dict[str, tuple[str, ...]] = field(default_factory=lambda: {
        "primary": ("/cameras/right/image_raw/compressed",),
        "secondary": ("/cameras/left/image_raw/compressed",),
        "top": ("/cameras/top/image_raw/compressed",),
        "wrist": ("/cameras/wrist/image_raw/compressed",)})
    joy: tuple[str, ...] = ("/joy",)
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
        doc = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise LolaDataError(f"{path}: cannot read the topic map ({exc})") from exc
    base = TopicMap()
    known = {"arm", "gripper", "pose", "cameras", "joy", "reference", "tolerance_s", "max_gap_s"}
    bad = set(doc) - known
    if bad:
        raise LolaDataError(f"{path}: unknown field(s) {', '.join(sorted(bad))} (known: {', '.join(sorted(known))})")

    def topics(v) -> tuple[str, ...]:
        return (v,) if isinstance(v, str) else tuple(v)

    kw = {k: topics(doc[k]) for k in ("arm", "gripper", "pose", "joy") if k in doc}
    if "cameras" in doc:
        kw["cameras"] = {view: topics(t) for view, t in doc["cameras"].items()}
    if "tolerance_s" in doc:
        kw["tolerance_s"] = {**base.tolerance_s, **{k: float(v) for k, v in doc["tolerance_s"].items()}}
    for k in ("reference", "max_gap_s"):
        if k in doc:
            kw[k] = doc[k]
    return TopicMap(**{**base.__dict__, **kw})
