"""What the 7 stored action dims mean, per encoding: a data table the registry entries name.

Every OXE dataset is standardized to the 7-d layout Octo and OpenVLA use (`EEF_POS`: xyz, three
rotation dims, gripper absolute with 1 = open), but the numbers in those slots are not the same
kind of quantity everywhere: the sources document deltas, velocities, absolute target poses,
axis-angle rotations, planar moves. Each registry entry names its encoding here, so the store's
`action` names and `lola/source.json` say what the numbers are.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ActionEncoding:
    meaning: str
    names: tuple[str, ...]  # one per stored action dim


# name: (meaning, the stored action names)
_TABLE: dict[str, tuple[str, str]] = {
    "delta_eef_xyz_rpy_gripper": (
        "end-effector displacement xyz + roll/pitch/yaw change per step, gripper absolute (1 = open)",
        "delta_ee_x delta_ee_y delta_ee_z delta_ee_roll delta_ee_pitch delta_ee_yaw gripper_open"),
    "delta_eef_xyz_gripper": (
        "end-effector displacement xyz per step, no rotation (dims 3-5 are zero), gripper absolute (1 = open)",
        "delta_ee_x delta_ee_y delta_ee_z zero_3 zero_4 zero_5 gripper_open"),
    "delta_eef_xy_planar": (
        "planar end-effector displacement xy per step (dims 2-5 are zero), gripper constant 1 (open)",
        "delta_ee_x delta_ee_y zero_2 zero_3 zero_4 zero_5 gripper_open"),
    "delta_eef_xyz_axis_angle_gripper": (
        "end-effector displacement xyz + axis-angle rotation residual per step, gripper absolute (1 = open)",
        "delta_ee_x delta_ee_y delta_ee_z delta_ee_axis_angle_x delta_ee_axis_angle_y delta_ee_axis_angle_z "
        "gripper_open"),
    "eef_velocity_xyz_rpy": (
        "end-effector linear velocity xyz + angular velocity, gripper constant 0 (closed)",
        "vel_ee_x vel_ee_y vel_ee_z vel_ee_roll vel_ee_pitch vel_ee_yaw gripper_open"),
    "absolute_eef_xyz_rpy_gripper": (
        "target end-effector pose: position xyz + roll/pitch/yaw, gripper absolute (1 = open)",
        "ee_x ee_y ee_z ee_roll ee_pitch ee_yaw gripper_open"),
    "absolute_eef_xyz_ypr_gripper": (
        "target end-effector pose: position xyz + yaw/pitch/roll in that order, gripper absolute (1 = open)",
        "ee_x ee_y ee_z ee_yaw ee_pitch ee_roll gripper_open"),
}

ACTION_ENCODINGS: dict[str, ActionEncoding] = {
    name: ActionEncoding(meaning, tuple(names.split())) for name, (meaning, names) in _TABLE.items()}
