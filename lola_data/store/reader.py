"""Reading a store: list its datasets, read episode metadata, any frame's columns by
(episode, frame) with random access, and decoded video frames by timestamp.

It reads what our writer writes and what LeRobot 0.6.1 writes: files are found through the
episodes table, never by arithmetic on indices, and nothing assumes one row group per episode.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lola_data.errors import StoreError
from lola_data.store import layout
from lola_data.store import metadata as md
from lola_data.store.features import FeatureSet
from lola_data.store.video import VideoFrameReader


class Store:
    """A folder of datasets (each a LeRobot v3.0 dataset folder)."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        if not self.root.is_dir():
            raise StoreError(f"{self.root}: no such store folder")

    def dataset_names(self) -> list[str]:
        return sorted(p.name for p in self.root.iterdir()
                      if p.is_dir() and not p.name.startswith(".") and (p / layout.INFO_PATH).exists())

    def open(self, name: str) -> "DatasetReader":
        return DatasetReader(self.root / name)

    def staged_counts(self) -> dict[str, int]:
        """Episodes staged but not yet sealed, per dataset (an interrupted conversion)."""
        base = self.root / ".staging"
        if not base.is_dir():
            return {}
        return {p.name: sum(1 for e in (p / "episodes").glob("ep-*")) for p in base.iterdir() if p.is_dir()}


@dataclass(frozen=True)
class EpisodeInfo:
    index: int
    length: int
    tasks: list[str]
    from_index: int
    row: dict  # the whole episodes-table row (file locations, per-camera timestamps)


class DatasetReader:
    def __init__(self, root: str | Path, *, max_open_videos: int = 8, cached_row_groups: int = 16):
        self.root = Path(root)
        self.info = md.read_info(self.root)
        self.features = FeatureSet.from_dict(self.info["features"])
        self.fps: int = self.info["fps"]
        self._videos = VideoFrameReader(max_open_videos)
        self._files: dict[Path, tuple[pq.ParquetFile, np.ndarray, np.ndarray]] = {}
        self._groups: OrderedDict[tuple[Path, int], pa.Table] = OrderedDict()
        self._max_groups = cached_row_groups

    @property
    def name(self) -> str:
        return self.root.name

    @cached_property
    def tasks(self) -> list[str]:
        return md.read_tasks(self.root)

    @cached_property
    def episodes(self) -> pa.Table:
        return md.read_episodes(self.root)

    @cached_property
    def _episode_rows(self) -> list[dict]:
        return self.episodes.to_pylist()

    @property
    def num_episodes(self) -> int:
        return self.episodes.num_rows

    @property
    def num_frames(self) -> int:
        return int(self.info["total_frames"])

    def episode(self, episode_index: int) -> EpisodeInfo:
        rows = self._episode_rows
        if not 0 <= episode_index < len(rows) or rows[episode_index]["episode_index"] != episode_index:
            raise StoreError(f"{self.root}: no episode {episode_index} (dataset has {len(rows)})")
        r = rows[episode_index]
        return EpisodeInfo(episode_index, r["length"], list(r["tasks"]), r["dataset_from_index"], r)

    def episode_stats(self, episode_index: int) -> dict:
        """Per-episode stats, read from the one episodes file that holds this episode's row."""
        loc = self.episode(episode_index).row
        path = self.root / layout.EPISODES_PATH.format(chunk_index=loc["meta/episodes/chunk_index"],
                                                       file_index=loc["meta/episodes/file_index"])
        row = pq.read_table(path, filters=[("episode_index", "==", episode_index)]).to_pylist()[0]
        keys = [f.key for f in self.features.all if f.dtype != "string"]
        return md.stats_from_row(row, keys)

    # --- frame columns ------------------------------------------------------------------------

    def _data_path(self, ep: EpisodeInfo) -> Path:
        return self.root / self.info["data_path"].format(chunk_index=ep.row["data/chunk_index"],
                                                         file_index=ep.row["data/file_index"])

    def _file(self, path: Path) -> tuple[pq.ParquetFile, np.ndarray, np.ndarray]:
        """(file, first global index of each row group, cumulative rows), cached per file."""
        if path not in self._files:
            try:
                pf = pq.ParquetFile(path)
            except (OSError, pa.ArrowInvalid) as exc:
                raise StoreError(f"{path}: cannot read ({exc})") from exc
            meta = pf.metadata
            idx_col = [meta.schema.column(j).path for j in range(meta.num_columns)].index("index")
            sizes = np.array([meta.row_group(g).num_rows for g in range(meta.num_row_groups)], dtype=np.int64)
            stats = [meta.row_group(g).column(idx_col).statistics for g in range(meta.num_row_groups)]
            if all(s is not None and s.has_min_max for s in stats):
                firsts = np.array([s.min for s in stats], dtype=np.int64)
            else:  # no statistics: read the index column once
                index = pf.read(columns=["index"]).column("index").to_numpy()
                firsts = index[np.concatenate([[0], np.cumsum(sizes)[:-1]])]
            self._files[path] = (pf, firsts, np.cumsum(sizes))
        return self._files[path]

    def _row_group(self, path: Path, pf: pq.ParquetFile, g: int) -> pa.Table:
        key = (path, g)
        table = self._groups.pop(key, None)
        if table is None:
            table = pf.read_row_group(g)
            while len(self._groups) >= self._max_groups:
                self._groups.popitem(last=False)
        self._groups[key] = table
        return table

    def frames(self, episode_index: int, frame_indices: np.ndarray | list[int] | None = None,
               columns: list[str] | None = None) -> dict[str, Any]:
        """Parquet columns of some frames of one episode, as numpy arrays (images decoded)."""
        ep = self.episode(episode_index)
        fi = np.arange(ep.length) if frame_indices is None else np.asarray(frame_indices, dtype=np.int64)
        if fi.size and (fi.min() < 0 or fi.max() >= ep.length):
            raise StoreError(f"{self.root}: episode {episode_index} has {ep.length} frames, asked for {fi.tolist()}")
        path = self._data_path(ep)
        pf, firsts, _ = self._file(path)
        wanted = ep.from_index + fi
        names = columns or [f.key for f in self.features.column_features]
        parts: dict[str, list] = {n: [] for n in names}
        order = []
        for g in np.unique(np.searchsorted(firsts, wanted, side="right") - 1):
            table = self._row_group(path, pf, int(g))
            idx = table.column("index").to_numpy()
            sel = np.nonzero(np.isin(wanted, idx))[0]
            rows = np.searchsorted(idx, wanted[sel])
            order.append(sel)
            for n in names:
                parts[n].append(table.column(n).take(pa.array(rows)))
        pos = np.argsort(np.concatenate(order)) if order else np.array([], dtype=np.int64)
        return {n: self._to_numpy(n, pa.concat_arrays([c.combine_chunks() for c in parts[n]]).take(pa.array(pos)))
                for n in names}

    def _to_numpy(self, key: str, arr: pa.Array) -> np.ndarray:
        f = next(f for f in self.features.all if f.key == key)
        if f.dtype == "image":
            return np.stack([cv2.cvtColor(cv2.imdecode(np.frombuffer(b, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
                             for b in arr.field("bytes").to_pylist()])
        if isinstance(arr.type, pa.FixedSizeListType):
            return arr.flatten().to_numpy(zero_copy_only=False).reshape(len(arr), -1)
        return arr.to_numpy(zero_copy_only=False)

    def frame(self, episode_index: int, frame_index: int) -> dict[str, Any]:
        """Every column of one frame, plus decoded video frames and the task string."""
        out = {k: v[0] for k, v in self.frames(episode_index, [frame_index]).items()}
        for key in self.features.video_keys:
            out[key] = self.video_frames(episode_index, key, [frame_index])[0]
        out["task"] = self.tasks[int(out["task_index"])]
        return out

    # --- video --------------------------------------------------------------------------------

    def video_path(self, episode_index: int, key: str) -> Path:
        row = self.episode(episode_index).row
        return self.root / self.info["video_path"].format(video_key=key, chunk_index=row[f"videos/{key}/chunk_index"],
                                                          file_index=row[f"videos/{key}/file_index"])

    def video_frames(self, episode_index: int, key: str, frame_indices: np.ndarray | list[int]) -> np.ndarray:
        """uint8 [K, H, W, 3] frames of one camera at the given frame indices of an episode."""
        if key not in self.features or not self.features[key].is_video:
            raise StoreError(f"{self.root}: {key!r} is not a video feature")
        ep = self.episode(episode_index)
        fi = np.asarray(frame_indices, dtype=np.int64)
        if fi.size and (fi.min() < 0 or fi.max() >= ep.length):
            raise StoreError(f"{self.root}: episode {episode_index} has {ep.length} frames, asked for {fi.tolist()}")
        start = ep.row[f"videos/{key}/from_timestamp"]
        return self._videos.frames_at(self.video_path(episode_index, key), start + fi / self.fps, self.fps)

    def close(self) -> None:
        self._videos.close()
