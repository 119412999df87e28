"""One source episode -> checked columns, per-frame tasks and camera segments for the writer.

Checks, each a skip with its reason (never a silent fix): the data file exists and holds the
episode's rows (in v3.0 at the `index` range the episodes table gives); `frame_index` is
0..T-1; timestamps increase and follow 1/fps (a gap of more than half a frame is a dropped
frame); every task index is in the tasks table; every camera has its video and a frame within
LeRobot's tolerance for every row. Timestamp jitter under half a frame is kept (rows are
re-gridded to frame_index / fps, as LeRobot writes them) and noted. Frame contents (NaN,
shapes) are checked by the store's writer.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from lola_data.store import video_copy
from converters.lerobot.features import FeaturePlan
from converters.lerobot.source import SourceEpisode


class EpisodeSkip(Exception):
    """This episode cannot be converted (the message names it and the reason)."""


@dataclass
class LoadedEpisode:
    columns: dict[str, np.ndarray]
    tasks: list[str]
    segments: dict[str, Path]  # canonical video key -> packet-copied mp4
    notes: list[str] = field(default_factory=list)


def _rows(ep: SourceEpisode, needed: list[str]) -> pa.Table:
    if not ep.data_path.exists():
        raise EpisodeSkip(f"episode {ep.index}: data file {ep.data_path} is missing")
    try:
        pf = pq.ParquetFile(ep.data_path)
        have = set(pf.schema_arrow.names)
        missing = [c for c in needed if c not in have]
        if missing:
            raise EpisodeSkip(f"episode {ep.index}: {ep.data_path} has no column {missing[0]!r}")
        table = pq.read_table(ep.data_path, columns=needed, filters=[("episode_index", "==", ep.index)])
    except (OSError, pa.ArrowInvalid) as exc:
        raise EpisodeSkip(f"episode {ep.index}: {ep.data_path} cannot be read ({exc})") from None
    if table.num_rows != ep.length:
        raise EpisodeSkip(f"episode {ep.index}: {ep.data_path} holds {table.num_rows} rows, "
                          f"the episode list says {ep.length}")
    return table.take(pc.sort_indices(table, [("frame_index", "ascending")]))


def check_timing(ep: SourceEpisode, frame_index: np.ndarray, ts: np.ndarray, fps: int) -> list[str]:
    if not np.array_equal(frame_index, np.arange(len(frame_index))):
        bad = int(np.nonzero(frame_index != np.arange(len(frame_index)))[0][0])
        raise EpisodeSkip(f"episode {ep.index}: frame_index is not 0..{len(frame_index) - 1} "
                          f"(row {bad} has {int(frame_index[bad])}: a dropped or repeated frame)")
    dt = np.diff(ts)
    if dt.size and np.any(dt <= 0):
        k = int(np.nonzero(dt <= 0)[0][0]) + 1
        raise EpisodeSkip(f"episode {ep.index}: timestamps do not increase at frame {k} "
                          f"({ts[k - 1]:.4f}s then {ts[k]:.4f}s)")
    off = ts - (ts[0] + np.arange(len(ts)) / fps)
    if np.any(np.abs(off) > 0.5 / fps):
        k = int(np.nonzero(np.abs(off) > 0.5 / fps)[0][0])
        raise EpisodeSkip(f"episode {ep.index}: frame {k} is at {ts[k]:.4f}s, expected {ts[0] + k / fps:.4f}s at "
                          f"{fps} fps (a gap of {off[k]:+.4f}s)")
    notes = []
    if abs(ts[0]) > video_copy.TOLERANCE_S:
        notes.append(f"timestamps start at {ts[0]:.4f}s; stored from 0")
    jitter = float(np.max(np.abs(off)))
    if jitter > video_copy.TOLERANCE_S:
        notes.append(f"timestamp jitter up to {jitter:.4f}s; stored at frame_index / fps")
    return notes


def _image_column(ep: SourceEpisode, key: str, col: pa.ChunkedArray) -> np.ndarray:
    out = []
    for i, cell in enumerate(col.to_pylist()):
        data = cell.get("bytes") if isinstance(cell, dict) else None
        if data is None and isinstance(cell, dict) and cell.get("path"):
            p = ep.data_path.parents[2] / cell["path"] if not Path(cell["path"]).is_absolute() else Path(cell["path"])
            data = p.read_bytes() if p.exists() else None
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR) if data else None
        if img is None:
            raise EpisodeSkip(f"episode {ep.index}: {key}: frame {i} holds no decodable image")
        out.append(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
    return np.stack(out)


def _vector_column(col: pa.ChunkedArray, dtype: str, shape: list[int]) -> np.ndarray:
    arr = col.combine_chunks()
    if pa.types.is_list(arr.type) or pa.types.is_fixed_size_list(arr.type) or pa.types.is_large_list(arr.type):
        values = arr.flatten().to_numpy(zero_copy_only=False)
        return values.reshape(len(arr), -1).astype(dtype)
    values = arr.to_numpy(zero_copy_only=False)
    return values.astype(dtype) if dtype != "string" else values


def load_episode(ep: SourceEpisode, plan: FeaturePlan, tasks: dict[int, str], fps: int,
                 copy_cameras: set[str], workdir: Path) -> LoadedEpisode:
    """`copy_cameras`: canonical video keys whose packets are copied; other videos are decoded."""
    column_keys = [s for k, s in plan.source_of.items() if plan.features[k]["dtype"] != "video"]
    checked = ["index"] if ep.from_index is not None else []
    table = _rows(ep, column_keys + ["timestamp", "frame_index", "task_index"] + checked)
    index = table.column("index").to_numpy() if checked else None
    if index is not None and not np.array_equal(index, ep.from_index + np.arange(ep.length)):
        raise EpisodeSkip(f"episode {ep.index}: the episodes table puts it at index {ep.from_index}.."
                          f"{ep.from_index + ep.length - 1}, its rows hold index {int(index.min())}..{int(index.max())} "
                          "(LeRobot would load other rows for it)")
    ts = table.column("timestamp").to_numpy().astype(np.float64)
    notes = check_timing(ep, table.column("frame_index").to_numpy(), ts, fps)
    task_ids = table.column("task_index").to_numpy()
    unknown = sorted(set(task_ids.tolist()) - set(tasks))
    if unknown:
        raise EpisodeSkip(f"episode {ep.index}: task_index {unknown[0]} is not in the tasks table")
    frame_tasks = [tasks[int(t)] for t in task_ids]
    if not all(frame_tasks):
        raise EpisodeSkip(f"episode {ep.index}: a frame's task text is empty")
    columns: dict[str, np.ndarray] = {}
    segments: dict[str, Path] = {}
    for key, src_key in plan.source_of.items():
        spec = plan.features[key]
        if spec["dtype"] == "image":
            columns[key] = _image_column(ep, src_key, table.column(src_key))
        elif spec["dtype"] != "video":
            columns[key] = _vector_column(table.column(src_key), spec["dtype"], spec["shape"])
            continue
        else:
            ref = ep.videos[src_key]
            if not ref.path.exists():
                raise EpisodeSkip(f"episode {ep.index}: {src_key}: video {ref.path} is missing")
            try:
                if key in copy_cameras:  # the writer checks the segment and samples it for stats
                    segments[key] = workdir / f"{key}.mp4"
                    video_copy.copy_episode(ref.path, ref.from_timestamp, ts, fps, segments[key])
                    continue
                columns[key] = video_copy.decode_episode(ref.path, ref.from_timestamp, ts)
            except video_copy.VideoDefect as exc:
                raise EpisodeSkip(f"episode {ep.index}: {src_key}: {exc}") from None
            if len(columns[key]) != ep.length:
                raise EpisodeSkip(f"episode {ep.index}: {src_key}: video gives {len(columns[key])} frames "
                                  f"for {ep.length} rows")
        h, w = columns[key].shape[1:3]
        if [h, w] != spec["shape"][:2]:
            raise EpisodeSkip(f"episode {ep.index}: {src_key}: frames are {h}x{w}, info.json says "
                              f"{spec['shape'][0]}x{spec['shape'][1]}")
    return LoadedEpisode(columns, frame_tasks, segments, notes)
