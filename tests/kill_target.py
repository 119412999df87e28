"""A conversion that the kill test SIGKILLs at random instants: `python kill_target.py STORE N`.

It writes N deterministic episodes with tiny size caps, so it seals (commits) many times while
running, exactly as a long conversion would; re-running it resumes.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

from helpers import FPS, small_episode, small_features
from lola_data.store import DatasetSchema, DatasetWriter, episode_key

SCHEMA = replace(DatasetSchema(fps=FPS, features=small_features()), data_file_mb=0.003, video_file_mb=0.02)


def length_of(i: int) -> int:
    return 4 + (i * 5) % 7


def main(store: Path, n: int) -> None:
    with DatasetWriter(store, "ds", SCHEMA) as w:
        for i in range(n):
            key = episode_key(i)
            if w.done(key):
                continue
            cols, tasks = small_episode(SCHEMA.features, 0, i, length_of(i))
            w.add_episode(key, cols, tasks)
    print("finished", flush=True)


if __name__ == "__main__":
    main(Path(sys.argv[1]), int(sys.argv[2]))
