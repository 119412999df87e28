"""DatasetWriter: add whole episodes to one dataset of a store, resumably.

    schema = DatasetSchema(fps=30, features=FeatureSet.from_dict({...}), robot_type="franka")
    with DatasetWriter(store, "my_dataset", schema) as w:
        for key, episode in source:
            if w.done(key):
                continue                      # resume: finished in an earlier run
            w.add_episode(key, columns, tasks)  # validated, encoded, staged atomically
    # leaving the block seals every staged episode into the LeRobot part

Each episode is identified by a source key (a string that sorts in the order episodes should
appear, e.g. "shard-00003/000017"). Keys already sealed or staged are reported by `done`, so
re-running an interrupted conversion continues where it stopped. Several writers (processes,
Ray workers) may write one dataset at once: they stage independently and seals are serialized.
Each seal appends its episodes in key order after those already sealed, so for key order over
the whole dataset the writers stage only (`auto_seal=False`, `close(seal_staged=False)`) and
one seal follows (docs/store.md, "Several writers").
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from lola_data.errors import SchemaMismatchError, StoreError
from lola_data.store import layout
from lola_data.store.atomic import atomic_write_json
from lola_data.store.features import FeatureSet, check_columns, columns_from_frames
from lola_data.store.metadata import read_info
from lola_data.store.seal import MB, DatasetSchema, read_ledger, seal
from lola_data.store.staging import list_staged, stage_episode


class DatasetWriter:
    def __init__(self, store: str | Path, name: str, schema: DatasetSchema, *, threads: int | None = None,
                 auto_seal: bool = True):
        self.store, self.name = Path(store), name
        self.stage = layout.staging_dir(self.store, name)
        staged = list_staged(self.stage)
        self.schema = self._agree_on_schema(schema, staged_exist=bool(staged))
        self.auto_seal = auto_seal
        self._pool = ThreadPoolExecutor(max_workers=threads or max(2, (os.cpu_count() or 2)))
        self._done = set(read_ledger(self.store / name).values()) | {e.key for e in staged}
        self._added: set[str] = set()  # keys handed to this writer
        self._unsealed_bytes: dict[str, int] = {}
        self.episodes_added = 0
        self.frames_added = 0

    def _agree_on_schema(self, schema: DatasetSchema, staged_exist: bool) -> DatasetSchema:
        """The dataset (or, before its first seal, the staged episodes) fixes fps and features."""
        existing = self.store / self.name
        if (existing / layout.INFO_PATH).exists():
            info = read_info(existing)
            _require_same(schema, info["fps"], FeatureSet.from_dict(info["features"]), str(existing))
        path = self.stage / "schema.json"
        if path.exists() and staged_exist:
            pinned = DatasetSchema.from_json(json.loads(path.read_text()))
            _require_same(schema, pinned.fps, pinned.features, str(path))
        else:
            atomic_write_json(path, schema.to_json())
        return schema

    # --- the API ------------------------------------------------------------------------------

    def done(self, key: str) -> bool:
        """True if the episode with this source key is already in the store or staged."""
        return key in self._done

    def add_episode(self, key: str, columns: Mapping[str, Any] | None = None,
                    tasks: str | Sequence[str] | None = None, *, frames: Sequence[Mapping] | None = None,
                    segments: Mapping[str, Path] | None = None) -> bool:
        """Validate, encode and stage one episode; False if its key was already done.

        Give either `columns` ({feature: array [T, ...]}) with `tasks` (one string, or one per
        frame), or `frames` (a list of per-frame dicts, each with every feature and "task").
        Raises FrameError naming the episode, frame and feature on bad input; nothing of a bad
        episode reaches the store. `segments` ({video key: mp4}) hands over already encoded
        camera streams, 0-based at k / fps, kept without re-encoding; their frames need not be
        in `columns` (only the frames image stats sample are decoded).
        """
        if key in self._added:
            raise StoreError(f"{self.store / self.name}: episode key {key!r} was given twice in this run "
                             "(two source episodes map to one key)")
        if key in self._done:
            return False  # committed or staged by an earlier run: resuming
        if frames is not None:
            columns, tasks = columns_from_frames(key, self.schema.features, frames)
        cols, task_list = check_columns(key, self.schema.features, columns or {}, tasks if tasks is not None else [],
                                        frozenset(segments or ()))
        staged = stage_episode(self.stage, key, self.schema.features, cols, task_list, self.schema.fps,
                               self.schema.video, self._pool, dict(segments) if segments else None)
        self._done.add(key)
        self._added.add(key)
        if staged is None:
            return False
        self.episodes_added += 1
        self.frames_added += staged.length
        for k, n in staged.nbytes.items():
            self._unsealed_bytes[k] = self._unsealed_bytes.get(k, 0) + n
        if self.auto_seal and self._caps_reached():
            self.seal()
        return True

    def _caps_reached(self) -> bool:
        data = self._unsealed_bytes.get("data", 0) >= self.schema.data_file_mb * MB
        video = any(self._unsealed_bytes.get(k, 0) >= self.schema.video_file_mb * MB
                    for k in self.schema.features.video_keys)
        return data or video

    def seal(self) -> int:
        """Commit every staged episode (this writer's and any other's) into the dataset."""
        self._unsealed_bytes.clear()
        return seal(self.store, self.name, self.schema)

    def close(self, seal_staged: bool = True) -> None:
        if seal_staged:
            self.seal()
        self._pool.shutdown()

    def __enter__(self) -> "DatasetWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        # On an error the staged episodes stay staged; the next run seals them.
        self.close(seal_staged=exc_type is None)


def _require_same(schema: DatasetSchema, fps: int, features: FeatureSet, where: str) -> None:
    if fps != schema.fps:
        raise SchemaMismatchError(f"{where}: written at fps {fps}, the writer has fps {schema.fps}")
    schema.features.check_same(features, where)


def episode_key(index: int, prefix: str = "") -> str:
    """A source key that sorts numerically: episode_key(17, "shard-003/") -> 'shard-003/000000000017'."""
    return f"{prefix}{index:012d}"

