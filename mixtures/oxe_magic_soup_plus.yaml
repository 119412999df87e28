# OpenVLA's `oxe_magic_soup_plus` (prismatic/vla/datasets/rlds/oxe/mixtures.py), reproduced
# the way OpenVLA and Octo sample it: `weighting: size_scaled`, i.e. each weight is multiplied
# by the dataset's number of frames (transitions) and the products are normalized. A weight of
# 1.0 means "in proportion to its size"; below 1 down-weights large sets.
# These are per-sample fractions in expectation for OpenVLA (tf.data draws every frame's
# source at random); here they are exact per global batch.
name: oxe-magic-soup-plus
seed: 0
weighting: size_scaled
batch_size: 256

sample:
  views: [primary, secondary, wrist]
  image_size: 224
  history: {frames: 25, spacing_s: 0.1, view: primary, size: 112}
  resize: stretch
  action_horizon: 16
  state_width: 32
  action_width: 32
  normalization: q01_q99

datasets:
  - {name: fractal20220817_data, weight: 0.54087122203}
  - {name: kuka, weight: 0.8341046294}
  - {name: bridge_dataset, aliases: [bridge_orig, bridge], weight: 1.0}
  - {name: taco_play, weight: 2.0}
  - {name: jaco_play, weight: 1.0}
  - {name: berkeley_cable_routing, weight: 1.0}
  - {name: roboturk, weight: 2.0}
  - {name: viola, weight: 2.0}
  - {name: berkeley_autolab_ur5, weight: 2.0}
  - {name: toto, weight: 1.0}
  - {name: language_table, weight: 0.1}
  - {name: stanford_hydra_dataset_converted_externally_to_rlds, aliases: [stanford_hydra_dataset], weight: 2.0}
  - {name: austin_buds_dataset_converted_externally_to_rlds, aliases: [austin_buds_dataset], weight: 1.0}
  - {name: nyu_franka_play_dataset_converted_externally_to_rlds, aliases: [nyu_franka_play_dataset], weight: 3.0}
  - {name: furniture_bench_dataset_converted_externally_to_rlds, aliases: [furniture_bench_dataset], weight: 0.1}
  - {name: ucsd_kitchen_dataset_converted_externally_to_rlds, aliases: [ucsd_kitchen_dataset], weight: 2.0}
  - {name: austin_sailor_dataset_converted_externally_to_rlds, aliases: [austin_sailor_dataset], weight: 1.0}
  - {name: austin_sirius_dataset_converted_externally_to_rlds, aliases: [austin_sirius_dataset], weight: 1.0}
  - {name: dlr_edan_shared_control_converted_externally_to_rlds, aliases: [dlr_edan_shared_control], weight: 1.0}
  - {name: iamlab_cmu_pickup_insert_converted_externally_to_rlds, aliases: [iamlab_cmu_pickup_insert], weight: 1.0}
  - {name: utaustin_mutex, weight: 1.0}
  - {name: berkeley_fanuc_manipulation, weight: 2.0}
  - {name: cmu_stretch, weight: 1.0}
  - {name: bc_z, weight: 0.2, note: OpenVLA uses v0.1.0 (later versions are broken)}
  - {name: fmb, aliases: [fmb_dataset], weight: 1.0}
  - {name: dobbe, weight: 0.2}
  - {name: droid, weight: 0.06}
