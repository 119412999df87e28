"""`lola-data convert lerobot`: LeRobot datasets (v2.0, v2.1, v3.0, as the hub lays them out) -> store.

Modules: `source` (the three on-disk layouts behind one episode list), `features` (source
features -> canonical ones: view names, state/action keys, normalized `names`), `views.yaml`
(the default camera-name table), `episode` (one episode's checks and columns), `convert` (the
run). Episode streams are cut out of LeRobot mp4s by `lola_data.store.video_copy`.
"""
