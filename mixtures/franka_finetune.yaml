# LoLA fine-tuning on the real Franka tasks (arXiv 2512.20166, its real-robot table), recorded
# with the Xbox teleop system.
#
# Where the data comes from: `lola-data teleop record` on the FR3 (20 Hz MCAP; docs/teleop.md),
# converted with `lola-data convert franka LOGS --out STORE` -> the store's `franka_teleop`. The
# operator's X press marks the end of each sub-task: the paper's sequential sub-task groups, so
# every frame's instruction is its sub-task's text (the episode's full instruction is kept in
# lola/franka_episodes.jsonl).
#
# Sample: the paper's (25 consecutive history frames, 16-step chunks, q01/q99) with the right
# camera as primary, the left as secondary and the wrist camera; the top-down camera is not a
# slot, because the fine-tune starts from the pretrained model (--init-from), whose current-view
# slots are pretrain.yaml's three (primary, secondary, wrist): a fourth slot would be an input
# pretraining never trained (Qwen: a fourth image block in the prompt) and, for the tiny
# backbone, another shape of its per-slot view embeddings, which --init-from refuses.
# The top camera stays in the store (observation.images.top) for a model trained with it. Idle anchors (no state dimension, joints in rad, gripper width and TCP pose, moving more
# than 1e-3 over 10 frames: the operator holding still at the start, between sub-tasks and at the
# end) are left out, as openpi's idle filter does for DROID.
name: lola-finetune-franka
seed: 0
weighting: fraction
batch_size: 256           # the paper gives no fine-tuning batch

sample:
  views: [primary, secondary, wrist]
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
  - name: franka_teleop
    weight: 1
    filters:
      - {type: idle, key: state, threshold: 1.0e-3, window: 10}
    note: Xbox teleop on the FR3, 20 Hz, sub-task text per frame
