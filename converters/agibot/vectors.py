"""The state and action vectors of AgiBot World episodes, as data: one name per dimension.

Order (docs/agibot.md explains the choice): arm-major, left before right; per arm the 7
joints, the gripper, the end-effector position and its quaternion (x, y, z, w, as stored);
then head, waist and base. The same order in state and action, so dimension i of the state
and of the action describe the same part of the robot.

Grippers come in two proprio layouts (`GRIPPERS`), told apart by the groups an episode holds:
`effector` (the dataset card's `*/effector/position` [N, 2], left then right) and `per_arm`
(`*/left_effector/position` and `*/right_effector/position`, [N, 1] each). Both fill the same
slots with the same units: the state is the opening in mm (larger = more open) and the action is
0 = fully open .. 1 = fully closed, stored as `1 - x` (`*_gripper_open`, 1 = open) so both grow
toward open, like every other dataset of the mixture; each episode is checked for that agreement.
"""

from __future__ import annotations

ARMS = ("left", "right")

# layout -> per arm: (h5 key under state/ or action/, column); the width is each key's columns per frame
GRIPPERS = {
    "effector": {"left": ("effector/position", 0), "right": ("effector/position", 1)},
    "per_arm": {"left": ("left_effector/position", 0), "right": ("right_effector/position", 0)},
}
GRIPPER_WIDTH = {"effector": 2, "per_arm": 1}

Layout = list[tuple[str, str, int]]  # (h5 key, name, column of the h5 array flattened per frame)


def _arms(prefix: str, gripper: str, layout: str) -> Layout:
    out = []
    for a, arm in enumerate(ARMS):
        key, col = GRIPPERS[layout][arm]
        out += [(f"{prefix}/joint/position", f"{arm}_joint_{j + 1}", a * 7 + j) for j in range(7)]
        out.append((f"{prefix}/{key}", f"{arm}_{gripper}", col))
        out += [(f"{prefix}/end/position", f"{arm}_ee_{c}", a * 3 + i) for i, c in enumerate("xyz")]
        out += [(f"{prefix}/end/orientation", f"{arm}_ee_q{c}", a * 4 + i) for i, c in enumerate("xyzw")]
    return out


def state_layout(layout: str) -> Layout:
    return _arms("state", "gripper_opening_mm", layout) + [
        ("state/head/position", "head_yaw", 0), ("state/head/position", "head_pitch", 1),
        ("state/waist/position", "waist_pitch", 0), ("state/waist/position", "waist_lift", 1),
        ("state/robot/position", "base_x", 0), ("state/robot/position", "base_y", 1),
        *[("state/robot/orientation", f"base_q{c}", i) for i, c in enumerate("xyzw")],
    ]


def action_layout(layout: str) -> Layout:
    return _arms("action", "gripper_open", layout) + [
        ("action/head/position", "head_yaw", 0), ("action/head/position", "head_pitch", 1),
        ("action/waist/position", "waist_pitch", 0), ("action/waist/position", "waist_lift", 1),
        ("action/robot/velocity", "base_forward_velocity", 0), ("action/robot/velocity", "base_yaw_rate", 1),
    ]


STATE = {name: state_layout(name) for name in GRIPPERS}
ACTION = {name: action_layout(name) for name in GRIPPERS}
INVERTED = {f"action/{key}" for arms in GRIPPERS.values() for key, _ in arms.values()}  # closedness -> 1 - x
OPTIONAL = {"state/robot/position", "state/robot/orientation", "action/robot/velocity"}  # often empty: zeros
STATE_NAMES = [n for _, n, _ in STATE["effector"]]
ACTION_NAMES = [n for _, n, _ in ACTION["effector"]]
COMMANDED = "action.commanded"  # bool per action dimension: did this frame carry a real command
