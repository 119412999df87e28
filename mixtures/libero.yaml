# LoLA fine-tuning on LIBERO (arXiv 2512.20166, its LIBERO table): the four evaluation suites,
# 10 tasks x 50 demonstrations each, one policy over all four (as openpi does; OpenVLA trains one
# per suite: set `enabled: false` on the other three).
#
# Where the data comes from (docs/finetune.md has the commands):
#   - the original release (LIBERO's download_libero_datasets.py: libero_spatial/, libero_object/,
#     libero_goal/, libero_10/, one HDF5 file per task) through
#     `lola-data convert libero SRC --out STORE --openvla` -> datasets libero_spatial, ...;
#   - or OpenVLA's regenerated RLDS release (openvla/modified_libero_rlds: libero_*_no_noops)
#     through `lola-data convert oxe` -> the same canonical form under the alias names.
# Views: agentview -> primary, eye-in-hand -> wrist (both routes). 20 Hz.
#
# Sample: the paper's pretraining sample (25 consecutive history frames, 16-step action chunks,
# 224 current views, 112 history frames, q01/q99 normalization) with its three view slots, so a
# pretrained LoLA loads as it is (`train --init-from`); LIBERO has no secondary camera (null).
# The no-op filter (OpenVLA's rule, threshold 1e-4) removes nothing from data converted with
# --openvla or from the no-op RLDS release, and every no-op anchor from a plain conversion; the
# mix report shows which.
name: lola-finetune-libero
seed: 0
weighting: fraction
batch_size: 256           # the paper gives no fine-tuning batch; 256 fits one 8-GPU node

sample:
  views: [primary, secondary, wrist]   # the pretrained slots; secondary is null for every LIBERO suite
  image_size: 224
  history:
    frames: 25
    spacing: {frames: 1}
    view: primary
    size: 112
  resize: stretch
  action_horizon: 16
  state_width: 48          # the pretrained widths (pretrain.yaml), so --init-from fits; LIBERO uses 15 (state) and 7 (action)
  action_width: 48
  normalization: q01_q99

filters:
  - {type: noop, threshold: 1.0e-4}

datasets:
  - {name: libero_spatial, aliases: [libero_spatial_no_noops], weight: 1, views: {secondary: null}, note: "same layout, different spatial relations"}
  - {name: libero_object, aliases: [libero_object_no_noops], weight: 1, views: {secondary: null}, note: "same layout, different objects"}
  - {name: libero_goal, aliases: [libero_goal_no_noops], weight: 1, views: {secondary: null}, note: "same objects, different goals"}
  - {name: libero_10, aliases: [libero_10_no_noops], weight: 1, views: {secondary: null}, note: "LIBERO-Long, ten long-horizon tasks"}
