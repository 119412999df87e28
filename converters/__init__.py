"""Source-format converters, one package per format (filled in by issues #3, #5 and #6).

Each converter maps its source onto the canonical features of docs/contract.md and writes through
`lola_data.store.writer.DatasetWriter`, which makes every conversion atomic and resumable.
"""
