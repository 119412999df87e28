"""The one small protocol every robot backend implements (the simulator here; a real FR3 driver
elsewhere: see docs/teleop.md). The recorder only ever talks to a robot through it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

CAMERAS = ("right", "left", "top", "wrist")  # right = primary, left = secondary


@dataclass(frozen=True)
class RobotState:
    stamp_ns: int
    joints: np.ndarray  # [7] rad
    gripper_width: float  # m, 0 (closed) .. 0.08 (open)
    ee_pose: np.ndarray  # 4x4 TCP pose in the base frame


class Robot(Protocol):
    def read_state(self) -> RobotState: ...

    def send(self, target_pose: np.ndarray, gripper_open: bool) -> None:
        """Command a TCP target (4x4, base frame) and the gripper (True = open)."""

    def advance(self, seconds: float) -> None:
        """Let `seconds` of robot time pass (a real robot sleeps; the simulator integrates)."""

    def grab(self, camera: str) -> tuple[int, np.ndarray]:
        """(capture stamp in ns, uint8 RGB image) of one camera."""
