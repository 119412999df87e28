# Camera names found in LeRobot datasets -> the store's view names (DESIGN.md: primary, secondary,
# top, wrist, wrist_left, wrist_right). A source key is looked up without its `observation.images.`
# prefix, lower-cased. Names not listed keep their own (sanitized) name; `--views map.yaml`
# overrides any entry. Where a table entry would give two cameras one view, the conversion stops.
primary:
  - image             # LIBERO ports (physical-intelligence/libero), piper, Bridge/Fractal ports
  - agentview
  - agentview_image
  - front
  - cam_front
  - webcam
  - laptop            # SO-100/101 recordings
  - global
  - exterior_image_1_left   # DROID
  - rgb
  - image_0
secondary:
  - image2
  - image_1
  - side
  - cam_low           # ALOHA's low front camera
  - phone
  - exterior_image_2_left
top:
  - top
  - cam_high          # ALOHA's overhead camera
  - overhead
  - up
  - cam_top
wrist:
  - wrist_image
  - wrist
  - cam_wrist
  - hand
  - eye_in_hand
  - robot0_eye_in_hand_image
  - wrist_image_left
  - hand_image
wrist_left:
  - cam_left_wrist
  - left_wrist
  - wrist_left
  - left_wrist_image
wrist_right:
  - cam_right_wrist
  - right_wrist
  - wrist_right
  - right_wrist_image
