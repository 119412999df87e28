"""Franka teleoperation logs (MCAP and .db3 files, rosbag2 folders, folders of them) -> store datasets.

`sources` (open a log, count every topic, keep the raw messages of candidate topics), `decode`
(CDR decoders from embedded or default definitions), `topics` (the topic map, joint names and
freshness tolerances, as data), `roles` (what each role accepts and takes from a message),
`cameras` (image topics -> views, frame decoding), `read` (roles -> time-stamped streams),
`resample` (a fixed fps clock, as-of sampling, drop accounting), `convert` (episodes -> store).
Docs: docs/teleop.md.
"""
