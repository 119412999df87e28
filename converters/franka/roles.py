"""What each role of the topic map accepts and takes from a message, as data and small pickers.

Message types are matched by their last name component, so ROS 2 (`sensor_msgs/msg/JointState`),
Foxglove protobuf (`foxglove.CompressedImage`) and JSON loggers (`JointState`) all fit. Joints
are picked by name (the topic map's `arm_joints` / `gripper_joints`), never by position.
"""

from __future__ import annotations

import base64
import re
from typing import Any

import numpy as np

from lola_data.errors import LolaDataError

ROLE_TYPES: dict[str, tuple[str, ...]] = {
    "arm": ("JointState",),
    "gripper": ("JointState",),
    "pose": ("PoseStamped", "FrankaRobotState"),  # FrankaRobotState: its o_t_ee is the measured EE pose
    "joy": ("Joy",),
    "camera": ("CompressedImage", "Image", "RawImage"),
}


def short_type(msgtype: str) -> str:
    return re.split(r"[/.]", msgtype)[-1] if msgtype else ""


def role_kind(role: str) -> str:
    return "camera" if role.startswith("camera:") else role


def accepts(role: str, msgtype: str) -> bool:
    return short_type(msgtype) in ROLE_TYPES[role_kind(role)]


def is_image_type(msgtype: str) -> bool:
    return short_type(msgtype) in ROLE_TYPES["camera"]


def field(msg: Any, name: str) -> Any:
    return msg[name] if isinstance(msg, dict) else getattr(msg, name)


def has(msg: Any, name: str) -> bool:
    return name in msg if isinstance(msg, dict) else hasattr(msg, name)


class JointPicker:
    """Positions of named joints from JointState messages, in the topic map's order. The first
    candidate name list that the topic's first message carries in full is used throughout."""

    def __init__(self, where: str, role: str, candidates: tuple[tuple[str, ...], ...]):
        self.where, self.role, self.candidates = where, role, candidates
        self.names: tuple[str, ...] | None = None
        self._seen: list[str] | None = None
        self._index: list[int] = []

    def __call__(self, msg: Any, k: int) -> np.ndarray:
        names = [str(n) for n in field(msg, "name")]
        pos = np.asarray(field(msg, "position"), np.float64)
        if len(names) != len(pos):
            raise LolaDataError(f"{self.where}: message {k}: {len(names)} joint names but {len(pos)} positions")
        if names != self._seen:
            if self.names is None:
                self.names = next((c for c in self.candidates if set(c) <= set(names)), None)
            if self.names is None or not set(self.names) <= set(names):
                want = " or ".join(", ".join(c) for c in ([self.names] if self.names else self.candidates))
                raise LolaDataError(f"{self.where}: message {k}: {self.role} joints {want} not all on the topic "
                                    f"(it has: {', '.join(names) or 'no joint names'}); set {self.role}_joints "
                                    "in the topic map")
            self._seen, self._index = names, [names.index(n) for n in self.names]
        return pos[self._index]


def pose(msg: Any) -> tuple[np.ndarray, np.ndarray]:
    p = field(field(msg, "o_t_ee") if has(msg, "o_t_ee") else msg, "pose")
    pos, ori = field(p, "position"), field(p, "orientation")
    return (np.array([field(pos, k) for k in "xyz"], np.float64),
            np.array([field(ori, k) for k in "xyzw"], np.float64))


def _bytes(data: Any) -> bytes:
    if isinstance(data, str):  # JSON loggers (Foxglove's JSON schemas) send bytes as base64
        return base64.b64decode(data)
    return bytes(np.asarray(data, np.uint8).tobytes()) if not isinstance(data, bytes) else data


def image(msg: Any) -> tuple:
    """('compressed', format, bytes) or ('raw', encoding, height, width, step, big-endian, bytes)."""
    if has(msg, "encoding") and has(msg, "height"):  # sensor_msgs/Image, foxglove RawImage
        big = bool(field(msg, "is_bigendian")) if has(msg, "is_bigendian") else False
        return ("raw", str(field(msg, "encoding")), int(field(msg, "height")), int(field(msg, "width")),
                int(field(msg, "step")), big, _bytes(field(msg, "data")))
    return ("compressed", str(field(msg, "format")), _bytes(field(msg, "data")))


def joy(msg: Any) -> dict:
    return {"axes": np.asarray(field(msg, "axes"), np.float32), "buttons": np.asarray(field(msg, "buttons"), np.int32)}
