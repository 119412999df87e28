# LoLA pretraining mixture (arXiv 2512.20166): the paper's 27 datasets with the paper's
# percentages, as given. Weights are target fractions of samples (`weighting: fraction`):
# they are normalized over the datasets present and NOT multiplied by dataset sizes again.
#
# The numbers do not add up, and that is the paper's, not ours:
#   - the 26 OXE percentages sum to 101.4% (with "<0.1" counted as 0); with AgiBot World's 7.1%
#     the paper's 27 numbers sum to 108.5%;
#   - UCSD Kitchen and DLR EDAN are listed as "<0.1"; we use 0.05 each, so this file's
#     weights sum to 108.6;
#   - Berkeley Fanuc's 8.8 looks like a typo for 0.8 (415 episodes, weight 2.0 in OpenVLA's
#     magic_soup_plus, yet 8.8% would put it level with FMB's 8,611 episodes; with 0.8 the
#     total is 100.5%, normal rounding). We keep the paper's 8.8; set it to 0.8 here if you
#     agree with the typo reading.
# Everything is normalized before sampling, so the realized fractions are weight / 108.6.
#
# Names are our store's dataset names (the TFDS directory names the OXE converter keeps);
# `aliases` lists the other names users meet (Octo/OpenVLA registry keys, renamed copies).
name: lola-pretrain
seed: 0
weighting: fraction
batch_size: 1280          # the paper's global batch

sample:
  views: [primary, secondary, wrist]
  image_size: 224
  history:
    frames: 25
    spacing: {frames: 1}  # the paper's history is consecutive frames, V_{t-24} .. V_t, at each dataset's own rate
    view: primary
    size: 112
  resize: stretch
  action_horizon: 16
  state_width: 48          # AgiBot World's state is 40-d, its action 36-d
  action_width: 48
  normalization: q01_q99

datasets:
  - {name: fractal20220817_data, weight: 14.3, note: Fractal (RT-1)}
  - {name: kuka, weight: 14.4}
  - {name: bridge_dataset, aliases: [bridge_orig, bridge], weight: 13.3, note: BridgeData V2}
  - {name: taco_play, weight: 3.0}
  - {name: jaco_play, weight: 0.5}
  - {name: berkeley_cable_routing, weight: 0.3}
  - {name: roboturk, weight: 2.4}
  - {name: viola, weight: 1.0}
  - {name: berkeley_autolab_ur5, weight: 1.2}
  - {name: toto, weight: 2.1}
  - {name: language_table, weight: 5.0}
  - {name: stanford_hydra_dataset_converted_externally_to_rlds, aliases: [stanford_hydra_dataset], weight: 5.0}
  - {name: austin_buds_dataset_converted_externally_to_rlds, aliases: [austin_buds_dataset], weight: 0.2}
  - {name: nyu_franka_play_dataset_converted_externally_to_rlds, aliases: [nyu_franka_play_dataset], weight: 0.7}
  - {name: furniture_bench_dataset_converted_externally_to_rlds, aliases: [furniture_bench_dataset], weight: 2.8}
  - {name: ucsd_kitchen_dataset_converted_externally_to_rlds, aliases: [ucsd_kitchen_dataset], weight: 0.05,
     note: 'paper: "<0.1"'}
  - {name: austin_sailor_dataset_converted_externally_to_rlds, aliases: [austin_sailor_dataset], weight: 2.5}
  - {name: austin_sirius_dataset_converted_externally_to_rlds, aliases: [austin_sirius_dataset], weight: 2.0}
  - {name: dlr_edan_shared_control_converted_externally_to_rlds, aliases: [dlr_edan_shared_control], weight: 0.05,
     note: 'paper: "<0.1"'}
  - {name: iamlab_cmu_pickup_insert_converted_externally_to_rlds, aliases: [iamlab_cmu_pickup_insert], weight: 1.0}
  - {name: utaustin_mutex, weight: 2.5}
  - {name: berkeley_fanuc_manipulation, weight: 8.8, note: 'paper value kept; likely a typo for 0.8 (see header)'}
  - {name: cmu_stretch, weight: 0.2}
  - {name: bc_z, weight: 7.7}
  - {name: fmb, aliases: [fmb_dataset], weight: 8.9}
  - {name: dobbe, weight: 1.6, note: 3.75 Hz source stored at 4 fps; history spacing uses the true rate}
  - {name: agibot_world, aliases: [agibot], weight: 7.1, views: {wrist: wrist_left},
     note: 'AgiBot World (108.5 - 101.4)'}
