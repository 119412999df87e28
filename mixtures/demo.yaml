# The mixture `make demo` samples: the synthetic datasets the demo writes itself.
# Weights are target fractions of samples (`weighting: fraction`), as in the paper.
name: demo
seed: 0
weighting: fraction
batch_size: 64            # global batch; ranks take contiguous slices of it

sample:
  views: [primary, secondary, wrist]   # current-frame slots, in this order
  image_size: 224
  history:
    frames: 25            # N, oldest first, ending at the anchor frame
    spacing_s: 0.2        # seconds between history frames, converted per dataset fps
    view: primary
    size: 112
  resize: stretch         # stretch | pad | crop
  action_horizon: 16
  state_width: 48          # AgiBot World's state is 40-d, its action 36-d
  action_width: 48
  normalization: mean_std # or q01_q99

datasets:
  - name: demo_synthetic
    weight: 30
    note: three cameras at 10 fps
  - name: demo_two_cam
    weight: 20
    note: primary + wrist only at 5 fps, so the secondary slot is masked
  - name: bridge_dataset
    aliases: [bridge_orig]
    weight: 15
    note: generated in the TFDS format and converted by `convert oxe`
  - name: fractal20220817_data
    weight: 15
    note: generated in the TFDS format and converted by `convert oxe` (3 Hz)
  - name: agibot_world
    weight: 10
    views: {wrist: wrist_left}   # two-armed: the left wrist camera fills the wrist slot
    note: generated raw release converted by `convert agibot` (30 fps, sub-task text per frame)
  - name: franka_teleop
    weight: 5
    note: two scripted Xbox-teleop episodes on the simulated FR3, recorded to MCAP, 20 fps
  - name: demo_one_cam
    weight: 5
    views: {primary: top}  # this robot's only camera is called `top`
    history_spacing_s: 0.5
    note: one camera at 15 fps
