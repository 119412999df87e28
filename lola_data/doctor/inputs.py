"""What the doctor reads of one dataset: never a video, only small columns and the sampling cache.

- the sampling cache's numeric arrays (state, action, task_index, the commanded mask) and its
  episode table; a stale cache is refused as everywhere (its message names the rebuild command);
- the data files' `timestamp`, `frame_index` and `index` columns (three columns of the parquet,
  read with `ParquetFile.read`: `read_table`'s dataset discovery costs 10x more on these sizes);
- the feature names, fps and tasks from `meta/`, and what the converter kept per episode in
  `lola/` (the source key, and from `lola/*_episodes.jsonl` the source task id and the
  episode-level instruction where the source has sub-task segments).

Reading everything as flat arrays over the dataset's frames (not one array per episode) is what
lets every check run as a handful of vectorized passes: per-episode Python loops cost ~20 us
an episode a check, which alone would exceed the 30 ms per 10,000 frames budget on short episodes.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from lola_data.cache import SampleCache
from lola_data.errors import StoreError
from lola_data.store import layout
from lola_data.store import metadata as md
from lola_data.store import stats as st


def _names(feature: dict | None, width: int) -> list[str]:
    names = (feature or {}).get("names")
    if isinstance(names, dict):  # {"motors": [...]}: the one list inside
        names = next(iter(names.values()), None)
    if not isinstance(names, list) or len(names) != width:
        return [f"dim_{i}" for i in range(width)]
    return [str(n) for n in names]


@dataclass
class DatasetInputs:
    name: str
    root: Path
    fps: int
    rate: float  # frames per second in fact: lola/source.json's true_fps, else fps
    episodes: np.ndarray  # int64 [E, 2]: first global frame row, length
    state: np.ndarray  # float64 [F, Ds]
    action: np.ndarray  # float64 [F, Da]
    commanded: np.ndarray | None  # bool [F, Da]; False: a held value, not a command
    state_names: list[str]
    action_names: list[str]
    task_index: np.ndarray  # int64 [F]
    tasks: list[str]
    timestamp: np.ndarray  # float64 [F], in global frame order
    frame_index: np.ndarray  # int64 [F]
    source_task: list  # per episode: the converter's source task id, or None
    episode_instruction: list  # per episode: the episode-level instruction (lola/ or its only task)
    stats: dict  # meta/stats.json, parsed
    cache: SampleCache

    @property
    def frames(self) -> int:
        return len(self.task_index)

    @cached_property
    def episode_of(self) -> np.ndarray:
        """int64 [F]: the episode each frame row belongs to."""
        return np.repeat(np.arange(len(self.episodes)), self.episodes[:, 1])

    @cached_property
    def first(self) -> np.ndarray:
        """bool [F]: the row is its episode's first frame."""
        out = np.zeros(self.frames, bool)
        out[self.episodes[:, 0]] = True
        return out

    @cached_property
    def local(self) -> np.ndarray:
        """int64 [F]: each row's frame number within its episode."""
        return np.arange(self.frames) - np.repeat(self.episodes[:, 0], self.episodes[:, 1])


def _timestamps(root: Path, frames: int) -> tuple[np.ndarray, np.ndarray]:
    """timestamp and frame_index of every row, placed by the global `index` column."""
    ts, fi = np.full(frames, np.nan), np.full(frames, -1, np.int64)
    files = sorted((root / "data").glob("*/*.parquet"))
    if not files:
        raise StoreError(f"{root / 'data'}: no data files")
    seen = 0
    for path in files:
        t = pq.ParquetFile(path).read(columns=["index", "timestamp", "frame_index"], use_threads=False)
        index = t.column("index").to_numpy()
        if len(index) and (index.min() < 0 or index.max() >= frames):
            raise StoreError(f"{path}: global index outside 0..{frames - 1} (the sampling cache has {frames} frames)")
        ts[index] = t.column("timestamp").to_numpy()
        fi[index] = t.column("frame_index").to_numpy()
        seen += len(index)
    if seen != frames or (fi < 0).any():
        raise StoreError(f"{root / 'data'}: {seen} rows for {frames} frames; run `lola-data validate`")
    return ts, fi


def _episode_meta(root: Path, count: int, tasks: list[str], task_index: np.ndarray,
                  episodes: np.ndarray) -> tuple[list, list]:
    """Per episode: the source task id and the episode-level instruction, from lola/ where kept."""
    keys: list[str | None] = [None] * count
    for path in sorted((root / "lola" / "episodes").glob("*/*.parquet")):
        t = pq.ParquetFile(path).read(columns=["episode_index", "key"], use_threads=False)
        for e, k in zip(t.column("episode_index").to_pylist(), t.column("key").to_pylist()):
            if 0 <= e < count:
                keys[e] = k
    rows: dict[str, dict] = {}
    for path in sorted((root / layout.SIDECAR_DIR).glob("*_episodes.jsonl")):
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError as e:
                raise StoreError(f"{path}:{n}: not JSON ({e.msg})") from None
            rows[str(row.get("key"))] = row
    source_task, instruction = [], []
    for e in range(count):
        row = rows.get(keys[e], {}) if keys[e] is not None else {}
        source_task.append(row.get("task_id"))
        text = row.get("instruction", row.get("task_name"))
        if text is None:  # no episode-level text kept: the episode's task, when it has one
            first, length = episodes[e]
            used = np.unique(task_index[first:first + length])
            text = tasks[int(used[0])] if len(used) == 1 else None
        instruction.append(text)
    return source_task, instruction


def load(root: Path) -> DatasetInputs:
    info = md.read_info(root)
    cache = SampleCache(root)
    episodes = np.asarray(cache.episodes, np.int64)
    frames = int(episodes[:, 1].sum()) if len(episodes) else 0
    state = np.asarray(cache.state, np.float64)
    action = np.asarray(cache.action, np.float64)
    task_index = np.asarray(cache.task_index, np.int64)
    tasks = md.read_tasks(root)
    source = {}
    if (root / layout.SOURCE_PATH).exists():
        source = json.loads((root / layout.SOURCE_PATH).read_text())
    ts, fi = _timestamps(root, frames)
    source_task, instruction = _episode_meta(root, len(episodes), tasks, task_index, episodes)
    feats = info["features"]
    return DatasetInputs(
        name=root.name, root=root, fps=int(info["fps"]), rate=float(source.get("true_fps") or info["fps"]),
        episodes=episodes, state=state, action=action,
        commanded=None if cache.commanded is None else np.asarray(cache.commanded, bool),
        state_names=_names(feats.get("observation.state"), state.shape[1]),
        action_names=_names(feats.get("action"), action.shape[1]),
        task_index=task_index, tasks=tasks, timestamp=ts, frame_index=fi, source_task=source_task,
        episode_instruction=instruction, stats=st.from_json(cache.manifest["stats"]), cache=cache)
