"""AgiBot World raw release (task JSON + proprio h5 + mp4) -> store datasets.

`layout` (where things are; cameras as data), `vectors` (state/action layout as data, with a
name per dimension), `episode` (one episode -> columns, defects handled), `convert` (jobs,
resume, report, in-process or on Ray), `raw_writer` (generating raw releases for tests and
the demo). Docs: docs/agibot.md.
"""
