"""`lola-data convert lerobot`: LeRobot datasets (v2.0, v2.1, v3.0, as the hub lays them out) -> store.

Modules: `source` (the three on-disk layouts behind one episode list), `features` (source
features -> canonical ones: view names, state/action keys, normalized `names`), `views.yaml`
(the default camera-name table), `video_copy` (episode streams cut out by packet copy, or
decoded for re-encoding), `episode` (one episode's checks and columns), `convert` (the run).
"""
