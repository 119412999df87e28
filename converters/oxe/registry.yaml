# The 26 Open X-Embodiment datasets of the LoLA mixture, as data.
#
# One entry per dataset, keyed by our store name (the TFDS directory name). Fields:
#   aliases    other names users meet (Octo/OpenVLA registry keys, renamed copies)
#   fps        control frequency; a non-integer rate is stored at the nearest integer fps
#              with `true_fps` recorded in lola/source.json (see docs/oxe.md)
#   cameras    view slot -> observation image key (primary / secondary / wrist); `bgr` lists
#              keys stored with swapped channels; `depth` lists depth keys (recorded, not converted)
#   language   where the instruction lives: a step key, and `codepoints` when it is int32 UTF-8 bytes
#   state      parts concatenated into observation.state, and one name per dimension
#   action     parts concatenated into the 7-d target [dx, dy, dz, droll, dpitch, dyaw, gripper]
#   action_encoding  what the 7 numbers are, as the source documents them: a name from
#              converters/oxe/action_encodings.py (gives the stored action names)
#   gripper    operations on the last action dim, in order: binarize, rel2abs, invert, clip
#              (all as Octo/OpenVLA do them; a final clip to [0, 1] always follows, 1 = open)
#   relabel    state_delta: action xyz/rpy := state[t+1] - state[t], last step dropped (Bridge)
#   keep_if    an episode-level boolean that must be true (Kuka: success)
#   doubt      a known doubt and the choice made (see docs/oxe.md); override with --registry
#
# Part syntax: `observation.state[0:6]` (a step key, "." between levels, optional slice),
# `zeros(3)`, `const(1)`, and the wrappers `invert(...)` (1 - x), `float(...)`, `quat2euler(...)`
# (x, y, z, w quaternion -> roll, pitch, yaw).

fractal20220817_data:
  aliases: [fractal, rt1]
  fps: 3
  cameras: {primary: image}
  language: {key: observation.natural_language_instruction}
  state:
    parts: [observation.base_pose_tool_reached, observation.gripper_closed]
    names: [ee_x, ee_y, ee_z, ee_quat_0, ee_quat_1, ee_quat_2, ee_quat_3, gripper_closed]
  action_encoding: delta_eef_xyz_rpy_gripper
  action: [action.world_vector, action.rotation_delta, action.gripper_closedness_action]
  gripper: [rel2abs]

kuka:
  fps: 10
  cameras: {primary: image}
  language: {key: observation.natural_language_instruction}
  state:
    parts: [observation.clip_function_input/base_pose_tool_reached, observation.gripper_closed]
    names: [ee_x, ee_y, ee_z, ee_quat_0, ee_quat_1, ee_quat_2, ee_quat_3, gripper_closed]
  action_encoding: delta_eef_xyz_rpy_gripper
  action: [action.world_vector, action.rotation_delta, action.gripper_closedness_action]
  gripper: [rel2abs]
  keep_if: success

bridge_dataset:
  aliases: [bridge_orig, bridge]
  fps: 5
  cameras: {primary: image_0, secondary: image_1}
  language: {key: language_instruction}
  state:
    parts: [observation.state]
    names: [ee_x, ee_y, ee_z, ee_roll, ee_pitch, ee_yaw, gripper]
  action_encoding: delta_eef_xyz_rpy_gripper
  action: [action]
  gripper: [binarize]
  relabel: state_delta
  doubt: OpenVLA also drops the first step (its action is all zeros); we keep it, as Octo does

taco_play:
  fps: 15
  cameras: {primary: rgb_static, wrist: rgb_gripper}
  depth: [depth_static, depth_gripper]
  language: {key: observation.natural_language_instruction}
  state:
    parts: ["observation.robot_obs[0:6]", "observation.robot_obs[6:7]"]
    names: [ee_x, ee_y, ee_z, ee_rx, ee_ry, ee_rz, gripper_width]
  action_encoding: delta_eef_xyz_rpy_gripper
  action: ["action.rel_actions_world[0:6]", "action.rel_actions_world[6:7]"]
  gripper: [clip]
  doubt: >-
    Octo and OpenVLA take robot_obs[7] as the gripper state, but the dataset documents index 6 as
    the gripper width and 7 as the first joint; we take 6; its action descriptions say x, y, z, yaw, pitch, roll and -1 = open, which CALVIN's own docs contradict (euler x, y, z; 1 = open): the references' clip is kept

jaco_play:
  fps: 10
  cameras: {primary: image, wrist: image_wrist}
  language: {key: observation.natural_language_instruction}
  state:
    parts: [observation.end_effector_cartesian_pos]
    names: [ee_pose_0, ee_pose_1, ee_pose_2, ee_pose_3, ee_pose_4, ee_pose_5, ee_pose_6]
  action_encoding: delta_eef_xyz_gripper
  action: [action.world_vector, zeros(3), action.gripper_closedness_action]
  gripper: [rel2abs]

berkeley_cable_routing:
  fps: 10
  cameras: {primary: image, secondary: top_image, wrist: wrist45_image}
  language: {key: observation.natural_language_instruction}
  state:
    parts: [observation.robot_state]
    names: [robot_state_0, robot_state_1, robot_state_2, robot_state_3, robot_state_4, robot_state_5, robot_state_6]
  action_encoding: eef_velocity_xyz_rpy
  action: [action.world_vector, action.rotation_delta, const(0)]

roboturk:
  fps: 10
  cameras: {primary: front_rgb}
  language: {key: observation.natural_language_instruction}
  state: {parts: [], names: []}
  action_encoding: delta_eef_xyz_rpy_gripper
  action: [action.world_vector, action.rotation_delta, action.gripper_closedness_action]
  gripper: [clip, invert]

viola:
  fps: 20
  cameras: {primary: agentview_rgb, wrist: eye_in_hand_rgb}
  language: {key: observation.natural_language_instruction}
  state:
    parts: [observation.joint_states, observation.gripper_states]
    names: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6, joint_7, gripper_width]
  action_encoding: delta_eef_xyz_rpy_gripper
  action: [action.world_vector, action.rotation_delta, action.gripper_closedness_action]
  gripper: [clip, invert]

berkeley_autolab_ur5:
  fps: 5
  cameras: {primary: image, wrist: hand_image}
  bgr: [hand_image]
  depth: [image_with_depth]
  language: {key: observation.natural_language_instruction}
  state:
    parts: ["observation.robot_state[6:14]"]
    names: [ee_x, ee_y, ee_z, ee_quat_0, ee_quat_1, ee_quat_2, ee_quat_3, gripper]
  action_encoding: delta_eef_xyz_rpy_gripper
  action: [action.world_vector, action.rotation_delta, action.gripper_closedness_action]
  gripper: [rel2abs]

toto:
  fps: 30
  cameras: {primary: image}
  language: {key: observation.natural_language_instruction}
  state:
    parts: [observation.state]
    names: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6, joint_7]
  action_encoding: delta_eef_xyz_rpy_gripper
  action: [action.world_vector, action.rotation_delta, float(action.open_gripper)]
  doubt: >-
    the source does not document its action; delta EEF as Octo/OpenVLA label it (EEF_POS)

language_table:
  fps: 10
  cameras: {primary: rgb}
  language: {key: observation.instruction, codepoints: true}
  state:
    parts: [observation.effector_translation]
    names: [ee_x, ee_y]
  action_encoding: delta_eef_xy_planar
  action: [action, zeros(4), const(1)]

stanford_hydra_dataset_converted_externally_to_rlds:
  aliases: [stanford_hydra_dataset, stanford_hydra]
  fps: 10
  cameras: {primary: image, wrist: wrist_image}
  bgr: [image, wrist_image]
  language: {key: language_instruction}
  state:
    parts: ["observation.state[0:3]", "observation.state[7:10]", "observation.state[24:25]"]
    names: [ee_x, ee_y, ee_z, ee_roll, ee_pitch, ee_yaw, gripper]
  action_encoding: delta_eef_xyz_rpy_gripper
  action: [action]
  gripper: [invert]

austin_buds_dataset_converted_externally_to_rlds:
  aliases: [austin_buds_dataset, austin_buds]
  fps: 20
  cameras: {primary: image, wrist: wrist_image}
  language: {key: language_instruction}
  state:
    parts: ["observation.state[0:8]"]
    names: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6, joint_7, gripper]
  action_encoding: delta_eef_xyz_rpy_gripper
  action: [action]
  gripper: [clip, invert]

nyu_franka_play_dataset_converted_externally_to_rlds:
  aliases: [nyu_franka_play_dataset, nyu_franka_play]
  fps: 3
  cameras: {primary: image, secondary: image_additional_view}
  depth: [depth, depth_additional_view]
  language: {key: language_instruction}
  state:
    parts: ["observation.state[7:13]"]
    names: [ee_x, ee_y, ee_z, ee_roll, ee_pitch, ee_yaw]
  action_encoding: delta_eef_xyz_rpy_gripper
  action: ["action[7:13]", "action[13:14]"]
  gripper: [clip]

furniture_bench_dataset_converted_externally_to_rlds:
  aliases: [furniture_bench_dataset, furniture_bench]
  fps: 10
  cameras: {primary: image, wrist: wrist_image}
  language: {key: language_instruction}
  state:
    parts: ["observation.state[0:7]", "observation.state[34:35]"]
    names: [ee_x, ee_y, ee_z, ee_quat_x, ee_quat_y, ee_quat_z, ee_quat_w, gripper_width]
  action_encoding: delta_eef_xyz_rpy_gripper
  action: ["action[0:3]", "quat2euler(action[3:7])", "action[7:8]"]
  gripper: [clip, invert]
  doubt: >-
    the source calls its action eef pos/quat velocities; recorded as per-step deltas (Octo/OpenVLA's EEF_POS)

ucsd_kitchen_dataset_converted_externally_to_rlds:
  aliases: [ucsd_kitchen_dataset, ucsd_kitchen]
  fps: 2
  cameras: {primary: image}
  language: {key: language_instruction}
  state:
    parts: ["observation.state[0:7]"]
    names: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6, joint_7]
  action_encoding: absolute_eef_xyz_rpy_gripper
  action: ["action[0:7]"]
  doubt: >-
    the source says end-effector position and orientation (convention unstated); recorded as an absolute pose, Octo/OpenVLA label it EEF_POS

austin_sailor_dataset_converted_externally_to_rlds:
  aliases: [austin_sailor_dataset, austin_sailor]
  fps: 20
  cameras: {primary: image, wrist: wrist_image}
  language: {key: language_instruction}
  state:
    parts: [observation.state]
    names: [ee_x, ee_y, ee_z, ee_quat_0, ee_quat_1, ee_quat_2, ee_quat_3, gripper]
  action_encoding: delta_eef_xyz_rpy_gripper
  action: [action]
  gripper: [clip, invert]

austin_sirius_dataset_converted_externally_to_rlds:
  aliases: [austin_sirius_dataset, austin_sirius]
  fps: 20
  cameras: {primary: image, wrist: wrist_image}
  language: {key: language_instruction}
  state:
    parts: [observation.state]
    names: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6, joint_7, gripper]
  action_encoding: delta_eef_xyz_rpy_gripper
  action: [action]
  gripper: [clip, invert]
  doubt: >-
    the Octo/OpenVLA registry labels this state POS_QUAT, but the catalog says 7 joint angles +
    gripper; we name the dims as joints

dlr_edan_shared_control_converted_externally_to_rlds:
  aliases: [dlr_edan_shared_control]
  fps: 5
  cameras: {primary: image}
  language: {key: language_instruction}
  state:
    parts: [observation.state]
    names: [ee_x, ee_y, ee_z, ee_yaw, ee_pitch, ee_roll, gripper]
  action_encoding: absolute_eef_xyz_ypr_gripper
  action: [action]
  gripper: [invert]
  doubt: >-
    the source describes its action as an EEF position + yaw/pitch/roll (scipy zxy), like its state; LeRobot's port calls it EEF velocity

iamlab_cmu_pickup_insert_converted_externally_to_rlds:
  aliases: [iamlab_cmu_pickup_insert]
  fps: 20
  cameras: {primary: image, wrist: wrist_image}
  language: {key: language_instruction}
  state:
    parts: ["observation.state[0:8]"]
    names: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6, joint_7, gripper]
  action_encoding: absolute_eef_xyz_rpy_gripper
  action: ["action[0:3]", "quat2euler(action[3:7])", "action[7:8]"]
  doubt: >-
    the source describes its action as an end-effector position + quaternion (absolute); Octo/OpenVLA label it EEF_POS

utaustin_mutex:
  fps: 20
  cameras: {primary: image, wrist: wrist_image}
  bgr: [image, wrist_image]
  language: {key: language_instruction}
  state:
    parts: ["observation.state[0:8]"]
    names: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6, joint_7, gripper]
  action_encoding: delta_eef_xyz_rpy_gripper
  action: [action]
  gripper: [clip, invert]

berkeley_fanuc_manipulation:
  fps: 10
  cameras: {primary: image, wrist: wrist_image}
  bgr: [image, wrist_image]
  language: {key: language_instruction}
  state:
    parts: ["observation.state[0:7]"]
    names: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6, gripper_open]
  action_encoding: delta_eef_xyz_rpy_gripper
  action: [action, "invert(observation.state[6:7])"]

cmu_stretch:
  fps: 10
  cameras: {primary: image}
  language: {key: language_instruction}
  state:
    parts: [observation.state]
    names: [pos_0, pos_1, pos_2, gripper]
  action_encoding: absolute_eef_xyz_rpy_gripper
  action: ["action[0:7]"]
  doubt: >-
    the source says ee pos + ee rot with no word of delta; recorded as an absolute pose, Octo/OpenVLA label it EEF_POS

bc_z:
  fps: 10
  cameras: {primary: image}
  language: {key: observation.natural_language_instruction}
  state:
    parts: [observation.present/xyz, observation.present/axis_angle, observation.present/sensed_close]
    names: [ee_x, ee_y, ee_z, ee_axis_angle_x, ee_axis_angle_y, ee_axis_angle_z, gripper_closed]
  action_encoding: delta_eef_xyz_axis_angle_gripper
  action: ["action.future/xyz_residual[0:3]", "action.future/axis_angle_residual[0:3]",
           "invert(action.future/target_close[0:1])"]

fmb:
  aliases: [fmb_dataset]
  fps: 10
  cameras: {primary: image_side_1, secondary: image_side_2, wrist: image_wrist_1}
  depth: [image_side_1_depth, image_side_2_depth, image_wrist_1_depth]
  language: {key: language_instruction}
  state:
    parts: [observation.eef_pose, observation.state_gripper_pose]
    names: [ee_pose_0, ee_pose_1, ee_pose_2, ee_pose_3, ee_pose_4, ee_pose_5, ee_pose_6, gripper]
  action_encoding: delta_eef_xyz_rpy_gripper
  action: [action]
  doubt: >-
    the source does not document its action; delta EEF as Octo/OpenVLA label it (EEF_POS), LeRobot's port calls it EEF velocity

dobbe:
  fps: 3.75
  cameras: {primary: wrist_image}
  language: {key: language_instruction}
  state:
    parts: [observation.state]
    names: [ee_x, ee_y, ee_z, ee_roll, ee_pitch, ee_yaw, gripper]
  action_encoding: delta_eef_xyz_rpy_gripper
  action: [action]
  doubt: >-
    its one camera is a hand-held gripper camera: Octo maps it to `wrist`, OpenVLA to `primary`;
    we follow OpenVLA (whose mixture the paper uses) so DobbE contributes history frames; its action is undocumented: delta EEF as Octo/OpenVLA label it (EEF_POS)

# Fine-tuning data (not in the pretraining mixture): OpenVLA's LIBERO suites regenerated without
# no-op steps (openvla `experiments/robot/libero/regenerate_libero_dataset.py` + its RLDS builder:
# images rotated 180 degrees and rendered at 256, state = ee_states (pos + axis-angle) + gripper_states,
# joint_state apart). They land in the same form as `convert libero --drop-noops --rotate-180`
# (converters/libero/layout.py), so specs list `libero_<suite>` with these as aliases.
libero_spatial_no_noops: &libero_no_noops
  fps: 20
  cameras: {primary: image, wrist: wrist_image}
  language: {key: language_instruction}
  state:
    parts: [observation.state, observation.joint_state]
    names: [ee_x, ee_y, ee_z, ee_axis_angle_x, ee_axis_angle_y, ee_axis_angle_z, gripper_finger_left,
            gripper_finger_right, joint_1, joint_2, joint_3, joint_4, joint_5, joint_6, joint_7]
  action_encoding: delta_eef_xyz_axis_angle_gripper
  action: [action]
  gripper: [clip, invert]
  doubt: >-
    OpenVLA labels the action EEF_POS (roll/pitch/yaw); LIBERO's OSC_POSE controller reads the three
    rotation numbers as an axis-angle delta, which is what we record; -1 = open as in OpenVLA's libero transform

libero_object_no_noops: *libero_no_noops
libero_goal_no_noops: *libero_no_noops
libero_10_no_noops: *libero_no_noops
