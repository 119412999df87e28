# franka_ros2 with four cameras published as /cam_<place>/image/compressed (realsense2_camera or
# usb_cam with image_transport's compressed plugin). Use: --topics converters/franka/topic_maps/franka_ros2_cam_views.yaml
arm: [/franka/joint_states, /joint_states]
gripper: [/franka_gripper/joint_states, /joint_states]
pose: [/franka_robot_state_broadcaster/current_pose, /franka_robot_state_broadcaster/robot_state]
cameras:
  primary: /cam_right/image/compressed
  secondary: /cam_left/image/compressed
  top: /cam_top/image/compressed
  wrist: /cam_wrist/image/compressed
arm_joints: [fr3_joint1, fr3_joint2, fr3_joint3, fr3_joint4, fr3_joint5, fr3_joint6, fr3_joint7]
gripper_joints: [fr3_finger_joint1, fr3_finger_joint2]
