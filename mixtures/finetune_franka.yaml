# Fine-tuning a pretrained LoLA on the Franka teleoperation data alone:
#   lola-data train --init-from RUN --store STORE --spec mixtures/finetune_franka.yaml --out RUN-franka
# The sample layout equals demo.yaml's (and pretrain.yaml's), so a run pretrained on those loads
# unchanged: the same view slots, history, horizon and padded widths.
name: finetune_franka
seed: 0
weighting: fraction
batch_size: 16

sample:
  views: [primary, secondary, wrist]
  image_size: 224
  history:
    frames: 25
    spacing_s: 0.2
    view: primary
    size: 112
  resize: stretch
  action_horizon: 16
  state_width: 48
  action_width: 48
  normalization: mean_std

datasets:
  - name: franka_teleop
    weight: 100
    note: Xbox-teleop episodes on the FR3 (simulated in `make demo`), recorded to MCAP at 20 Hz, `convert franka`
