"""The LIBERO release as data: its suites, its HDF5 layout and the canonical form we store.

The release (LIBERO's `scripts/create_dataset.py`) writes one file per task,
`<suite>/<task name>_demo.hdf5`:

    data                      attrs: problem_info (JSON: language_instruction, problem_name, ...),
                              env_args, bddl_file_name, macros_image_convention, num_demos, total
    data/demo_<n>/actions     float [T, 7]: delta eef xyz, delta axis-angle, gripper (-1 open, +1 close)
    data/demo_<n>/dones       uint8 [T] (1 on the last step)
    data/demo_<n>/obs/agentview_rgb, eye_in_hand_rgb   uint8 [T, 128, 128, 3], rendered upside down
    data/demo_<n>/obs/ee_pos [T, 3], ee_ori [T, 3] (axis-angle), gripper_states [T, 2], joint_states [T, 7]

Recorded at the environment's control rate, 20 Hz.
"""

from __future__ import annotations

from lola_data.errors import LolaDataError

SUITES = ("libero_spatial", "libero_object", "libero_goal", "libero_10", "libero_90")
FPS = 20
CAMERAS = {"agentview_rgb": "primary", "eye_in_hand_rgb": "wrist"}  # obs key -> canonical view
STATE_PARTS = ("ee_pos", "ee_ori", "gripper_states", "joint_states")  # concatenated in this order
STATE_NAMES = ("ee_x", "ee_y", "ee_z", "ee_axis_angle_x", "ee_axis_angle_y", "ee_axis_angle_z",
               "gripper_finger_left", "gripper_finger_right", *(f"joint_{i}" for i in range(1, 8)))
STATE_WIDTHS = {"ee_pos": 3, "ee_ori": 3, "gripper_states": 2, "joint_states": 7}
ACTION_ENCODING = "delta_eef_xyz_axis_angle_gripper"  # a row of converters/oxe/action_encodings.py
GRIPPER_OPS = ("clip", "invert")  # -1 open / +1 close -> 1 open / 0 closed, as OpenVLA's libero transform
RLDS_NAME = "{suite}_no_noops"  # OpenVLA's regenerated release of the same suite (registry.yaml)


class LiberoError(LolaDataError):
    """A LIBERO file or demo that cannot be read as the release lays it out."""
