"""Franka teleoperation logs (MCAP files, folders of them, rosbag2 folders) -> store datasets.

`topics` (the topic map and freshness tolerances, as data), `read` (MCAP/rosbag2 -> time-stamped
streams, salvaging truncated files), `resample` (a fixed fps clock, as-of sampling, drop
accounting), `convert` (episodes -> store). Docs: docs/teleop.md.
"""
