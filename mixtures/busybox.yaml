# LoLA fine-tuning on BusyBox (arXiv 2512.20166): the bimanual Aloha set, 1,253 demonstrations
# of 61 canonical tasks.
#
# Where the data comes from: the BusyBox release is a LeRobot v2.1 dataset; convert it with
# `lola-data convert lerobot SRC --out STORE` (DESIGN.md), which keeps Aloha's camera names
# (cam_high, cam_low, cam_left_wrist, cam_right_wrist). The store dataset is `busybox`.
#
# Sample: the paper's (25 consecutive history frames, 16-step chunks, q01/q99) with all four
# Aloha cameras: the high camera is the primary view, the low one secondary, the two wrist
# cameras the two-armed slots; the history comes from the high camera. Aloha's 14-d joint state
# and action fit the widths. Idle anchors (no state dimension moves more than 1e-3 rad over 10
# frames: the operator's pauses before and after a task) are left out, as openpi's idle filter
# does for DROID.
name: lola-finetune-busybox
seed: 0
weighting: fraction
batch_size: 256           # the paper gives no fine-tuning batch

sample:
  views: [primary, secondary, wrist_left, wrist_right]
  image_size: 224
  history:
    frames: 25
    spacing: {frames: 1}
    view: primary
    size: 112
  resize: stretch
  action_horizon: 16
  state_width: 48          # the pretrained model's widths (mixtures/pretrain.yaml): --init-from needs them
  action_width: 48
  normalization: q01_q99

datasets:
  - name: busybox
    weight: 1
    views: {primary: cam_high, secondary: cam_low, wrist_left: cam_left_wrist, wrist_right: cam_right_wrist}
    filters:
      - {type: idle, key: state, threshold: 1.0e-3, window: 10}
    note: bimanual Aloha, LeRobot v2.1 through convert lerobot
