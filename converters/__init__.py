"""Source-format converters, one package per format: OXE RLDS, AgiBot World, Franka logs.

Each converter maps its source onto the canonical features of docs/contract.md and writes through
`lola_data.store.writer.DatasetWriter`, which makes every conversion atomic and resumable.
"""
