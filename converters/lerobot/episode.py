"""One source episode -> checked columns, per-frame tasks and camera segments for the writer.

Checks, each a skip with its reason (never a silent fix): the data file exists and holds the
episode's rows (in v3.0 at the `index` range the episodes table gives); `frame_index` is
0..T-1 (a file without the column, as GR00T's, takes it from row order, noted); timestamps
increase and follow 1/fps (a gap of more than half a frame is a dropped frame); every task
index, and every value of a task column (`annotation.*`), is in the tasks table; float state
and action fit float32; every camera has a frame for every row (`align`). Timestamp jitter
under half a frame is kept (rows are re-gridded to frame_index / fps, as LeRobot writes them)
and noted. Frame contents (NaN, shapes) are checked by the store's writer.

The video rule (`align`): a row takes the frame at its timestamp, within LeRobot's tolerance,
as LeRobot does; when that leaves a row without a frame and the timestamps start a whole
number n of frames off the episode's video, the episode moves by n frames: row k takes the
episode's video frame k, its first row the first frame (GR00T's sets run one frame late,
0.05..20.80 s against frames at 0..20.75 s). The offset is noted per episode and camera. The
rejected alternative, picking the nearest frame and clamping at the end (what a nearest-frame
decoder does), pairs row k with frame k + 1, never shows the first frame and shows the last
one twice. Any other offset (not whole frames, or still a row without a frame) is a skip.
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


def _rows(ep: SourceEpisode, needed: list[str], notes: list[str]) -> pa.Table:
    """The episode's rows in frame order; without a `frame_index` column, in file order (noted)."""
    if not ep.data_path.exists():
        raise EpisodeSkip(f"episode {ep.index}: data file {ep.data_path} is missing")
    try:
        pf = pq.ParquetFile(ep.data_path)
        have = set(pf.schema_arrow.names)
        if "frame_index" not in have:
            needed = [c for c in needed if c != "frame_index"]
        missing = [c for c in needed if c not in have]
        if missing:
            raise EpisodeSkip(f"episode {ep.index}: {ep.data_path} has no column {missing[0]!r}")
        table = pq.read_table(ep.data_path, columns=needed, filters=[("episode_index", "==", ep.index)])
    except (OSError, pa.ArrowInvalid) as exc:
        raise EpisodeSkip(f"episode {ep.index}: {ep.data_path} cannot be read ({exc})") from None
    if table.num_rows != ep.length:
        raise EpisodeSkip(f"episode {ep.index}: {ep.data_path} holds {table.num_rows} rows, "
                          f"the episode list says {ep.length}")
    if "frame_index" not in have:
        notes.append("no frame_index column; frame_index taken from row order")
        return table.append_column("frame_index", pa.array(np.arange(table.num_rows), pa.int64()))
    return table.take(pc.sort_indices(table, [("frame_index", "ascending")]))


def align(ep: SourceEpisode, key: str, ts: np.ndarray, fps: int) -> tuple[np.ndarray, str | None]:
    """Times within the episode (from its start in the video) at which camera `key` gives the rows
    their frames, by the module's video rule, and the note on the offset (None when there is none)."""
    ref = ep.videos[key]
    times = video_copy.frame_times(ref.path, ref.from_timestamp, ref.to_timestamp)
    k = video_copy.first_unframed(times, ref.from_timestamp + ts)
    if k is None:
        return ts, None
    n = round(float(ts[0]) * fps)
    if n and abs(ts[0] - n / fps) <= video_copy.TOLERANCE_S and (
            video_copy.first_unframed(times, ref.from_timestamp + ts - n / fps) is None):
        late = "late" if n > 0 else "early"
        return ts - n / fps, (f"{key}: timestamps run {abs(n)} frame(s) ({abs(n) / fps:.4f}s) {late} against "
                              f"the video; row k takes the episode's frame k (the first row its first frame)")
    why = "" if abs(ts[0] - n / fps) <= video_copy.TOLERANCE_S else \
        f"; the timestamps start at {ts[0]:.4f}s, not a whole number of frames"
    raise EpisodeSkip(f"episode {ep.index}: {key}: no frame within {video_copy.TOLERANCE_S}s of row {k} "
                      f"(t={ts[k]:.4f}s) in the episode's part of {ref.path}{why}")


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


def _vector_column(ep: SourceEpisode, key: str, col: pa.ChunkedArray, dtype: str) -> np.ndarray:
    """The column as `dtype`; float64 -> float32 rounds each value to the nearest float32 (IEEE),
    and a finite value beyond float32's range is a skip, never an inf."""
    arr = col.combine_chunks()
    if pa.types.is_list(arr.type) or pa.types.is_fixed_size_list(arr.type) or pa.types.is_large_list(arr.type):
        values = arr.flatten().to_numpy(zero_copy_only=False).reshape(len(arr), -1)
    else:
        values = arr.to_numpy(zero_copy_only=False)
    if dtype == "string":
        return values
    if values.dtype.kind == "f" and np.dtype(dtype) == np.float32:
        big = np.isfinite(values) & (np.abs(values) > np.finfo(np.float32).max)
        if big.any():
            row = int(np.nonzero(big)[0][0])
            raise EpisodeSkip(f"episode {ep.index}: {key}: frame {row} holds {float(values[big][0]):g}, "
                              "beyond float32's range")
    return values.astype(dtype)


def _task_column(ep: SourceEpisode, key: str, values: np.ndarray, renumber: dict[int, int]) -> np.ndarray:
    """A task column's source task indices as the store's."""
    unknown = sorted(set(values.tolist()) - set(renumber))
    if unknown:
        raise EpisodeSkip(f"episode {ep.index}: {key}: task index {unknown[0]} is not in the tasks table")
    return np.array([renumber[int(v)] for v in values], dtype=values.dtype)


def load_episode(ep: SourceEpisode, plan: FeaturePlan, tasks: dict[int, str], fps: int, copy_cameras: set[str],
                 workdir: Path, *, renumber: dict[int, int]) -> LoadedEpisode:
    """`copy_cameras`: canonical video keys whose packets are copied; other videos are decoded.
    `renumber`: source task index -> the store's (for task columns)."""
    column_keys = [s for k, s in plan.source_of.items() if plan.features[k]["dtype"] != "video"]
    checked = ["index"] if ep.from_index is not None else []
    notes: list[str] = []
    table = _rows(ep, column_keys + ["timestamp", "frame_index", "task_index"] + checked, notes)
    index = table.column("index").to_numpy() if checked else None
    if index is not None and not np.array_equal(index, ep.from_index + np.arange(ep.length)):
        raise EpisodeSkip(f"episode {ep.index}: the episodes table puts it at index {ep.from_index}.."
                          f"{ep.from_index + ep.length - 1}, its rows hold index {int(index.min())}..{int(index.max())} "
                          "(LeRobot would load other rows for it)")
    ts = table.column("timestamp").to_numpy().astype(np.float64)
    notes += check_timing(ep, table.column("frame_index").to_numpy(), ts, fps)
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
            columns[key] = _vector_column(ep, src_key, table.column(src_key), spec["dtype"])
            if key in plan.task_columns:
                columns[key] = _task_column(ep, src_key, columns[key], renumber)
            continue
        else:
            ref = ep.videos.get(src_key)
            if ref is None or not ref.path.exists():
                where = ref.path if ref else "(none in the episodes table)"
                raise EpisodeSkip(f"episode {ep.index}: {src_key}: video {where} is missing")
            try:
                at, note = align(ep, src_key, ts, fps)
                notes += [note] if note else []
                if key in copy_cameras:  # the writer checks the segment and samples it for stats
                    segments[key] = workdir / f"{key}.mp4"
                    video_copy.copy_episode(ref.path, ref.from_timestamp, at, fps, segments[key])
                    continue
                columns[key] = video_copy.decode_episode(ref.path, ref.from_timestamp, at)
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
