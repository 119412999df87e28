"""The state and action vectors of AgiBot World episodes, as data: one name per dimension.

Order (docs/agibot.md explains the choice): arm-major, left before right; per arm the 7
joints, the gripper, the end-effector position and its quaternion (x, y, z, w, as stored);
then head, waist and base. The same order in state and action, so dimension i of the state
and of the action describe the same part of the robot.

Grippers: the state's `state/effector/position` is the opening in mm (larger = more open); the
action's `action/effector/position` is 0 = fully open .. 1 = fully closed. We store the state in
mm as recorded and the action as `1 - x` (`*_gripper_open`, 1 = open), so both grow toward open,
like every other dataset of the mixture; each episode is checked for that agreement.
"""

from __future__ import annotations

ARMS = ("left", "right")


def _arm(prefix: str, gripper: str) -> list[tuple[str, str, int]]:
    """(h5 key, name, column) triples of one vector; column indexes the h5 array flattened per frame."""
    out = []
    for a, arm in enumerate(ARMS):
        out += [(f"{prefix}/joint/position", f"{arm}_joint_{j + 1}", a * 7 + j) for j in range(7)]
        out.append((f"{prefix}/effector/position", f"{arm}_{gripper}", a))
        out += [(f"{prefix}/end/position", f"{arm}_ee_{c}", a * 3 + i) for i, c in enumerate("xyz")]
        out += [(f"{prefix}/end/orientation", f"{arm}_ee_q{c}", a * 4 + i) for i, c in enumerate("xyzw")]
    return out


STATE = _arm("state", "gripper_opening_mm") + [
    ("state/head/position", "head_yaw", 0), ("state/head/position", "head_pitch", 1),
    ("state/waist/position", "waist_pitch", 0), ("state/waist/position", "waist_lift", 1),
    ("state/robot/position", "base_x", 0), ("state/robot/position", "base_y", 1),
    *[("state/robot/orientation", f"base_q{c}", i) for i, c in enumerate("xyzw")],
]

ACTION = _arm("action", "gripper_open") + [
    ("action/head/position", "head_yaw", 0), ("action/head/position", "head_pitch", 1),
    ("action/waist/position", "waist_pitch", 0), ("action/waist/position", "waist_lift", 1),
    ("action/robot/velocity", "base_forward_velocity", 0), ("action/robot/velocity", "base_yaw_rate", 1),
]

INVERTED = {"action/effector/position"}  # stored as 1 - x (closedness -> openness)
OPTIONAL = {"state/robot/position", "state/robot/orientation", "action/robot/velocity"}  # often empty: zeros
STATE_NAMES = [n for _, n, _ in STATE]
ACTION_NAMES = [n for _, n, _ in ACTION]
