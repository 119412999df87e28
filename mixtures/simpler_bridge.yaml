# LoLA fine-tuning for SIMPLER's WidowX (Bridge) evaluation (arXiv 2512.20166, its SIMPLER table).
#
# Where the data comes from: BridgeData V2 in RLDS (the OXE release's `bridge_dataset`, or
# OpenVLA's `bridge_orig`), converted with `lola-data convert oxe SRC --out STORE --datasets
# bridge_dataset` (docs/oxe.md, docs/finetune.md). 5 Hz.
#
# Sample: the paper's (25 consecutive history frames, 16-step chunks, q01/q99) with the one
# camera SIMPLER's WidowX scenes render, Bridge's fixed over-the-shoulder image_0 (primary); the
# other Bridge cameras are left out on purpose, so train and evaluation see the same view.
name: lola-finetune-simpler-bridge
seed: 0
weighting: fraction
batch_size: 256           # the paper gives no fine-tuning batch

sample:
  views: [primary, secondary, wrist]   # the pretrained slots, so --init-from loads; SIMPLER renders one camera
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
  - name: bridge_dataset
    aliases: [bridge_orig, bridge]
    weight: 1
    views: {secondary: null, wrist: null}   # SIMPLER's evaluation sees the primary camera only
    note: BridgeData V2, WidowX 250, 5 Hz
