# LoLA fine-tuning for SIMPLER's Google robot evaluation (visual matching and variant
# aggregation; arXiv 2512.20166, its SIMPLER table).
#
# Where the data comes from: Fractal / RT-1 in RLDS (the OXE release's `fractal20220817_data`),
# converted with `lola-data convert oxe SRC --out STORE --datasets fractal20220817_data`
# (docs/oxe.md, docs/finetune.md). 3 Hz; its one camera is the head image (primary).
#
# Sample: the paper's (25 consecutive history frames, 16-step chunks, q01/q99); at 3 Hz the
# 25-frame history spans 8 seconds.
name: lola-finetune-simpler-fractal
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
  - name: fractal20220817_data
    aliases: [fractal, rt1]
    weight: 1
    views: {secondary: null, wrist: null}   # SIMPLER's evaluation sees the primary camera only
    note: Fractal (RT-1), Google robot, 3 Hz
