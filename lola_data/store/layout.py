"""Where things live in a store: LeRobot v3.0 path templates and lola-data's own places.

A STORE is a folder of datasets. `STORE/<name>/` is a complete LeRobotDataset v3.0;
`STORE/<name>/lola/` is our sidecar inside it (LeRobot ignores it). Work in progress never
lives inside a dataset folder: staged episodes and the seal lock are in `STORE/.staging/<name>/`,
and a snapshot being built is `STORE/.<name>.next/`, so the dataset folder only ever changes
by one atomic directory exchange (see `seal.py`).
"""

from __future__ import annotations

from pathlib import Path

CODEBASE_VERSION = "v3.0"
DEFAULT_CHUNK_SIZE = 1000  # files per chunk directory (not episodes)
DEFAULT_DATA_FILE_SIZE_IN_MB = 100
DEFAULT_VIDEO_FILE_SIZE_IN_MB = 200

DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"

# Our sidecar, inside the dataset folder (rebuildable from the LeRobot part + sources).
SIDECAR_DIR = "lola"
SOURCE_PATH = "lola/source.json"  # provenance: source dataset, converter, mapping, encodings
LEDGER_PATH = "lola/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"  # source key per episode
SEALS_PATH = "lola/seals.jsonl"  # one line per commit: when, how many episodes


def staging_dir(store: Path, name: str) -> Path:
    return store / ".staging" / name


def next_snapshot_dir(store: Path, name: str) -> Path:
    return store / f".{name}.next"


def next_file(chunk_index: int, file_index: int, chunks_size: int) -> tuple[int, int]:
    """The (chunk, file) pair after this one: LeRobot's `update_chunk_file_indices`."""
    if file_index + 1 >= chunks_size:
        return chunk_index + 1, 0
    return chunk_index, file_index + 1
