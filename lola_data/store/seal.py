"""Sealing: move staged episodes into the LeRobot part of a dataset, all at once or not at all.

LeRobot globs `data/*/*.parquet` and `meta/episodes/*/*.parquet`, so a dataset folder is only
consistent if its data files and metadata change together. A seal therefore builds the next
snapshot beside the dataset, in `STORE/.<name>.next/`: hard links to every existing file
(files are immutable once written, so this is O(files) and copies no bytes), plus new data
and video files holding the staged episodes, plus new metadata. One `renameat2` exchange then
swaps the snapshot in. A crash before the exchange leaves the old dataset untouched and the
staged episodes in place for the next seal; a crash after it leaves only cleanup, which the
next seal does. Seals are serialized by a lock in the staging folder.

New episodes always go into new files (file indices after the last used), so no existing
file is rewritten, unlike LeRobot's writer which re-muxes the growing mp4 per episode. Within
one seal, episodes are ordered by their source key, after the episodes already sealed (never
renumbered): one seal after all writers staged gives key order however many processes staged
them; writers that each seal as they go give key order within each seal, seal order across.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lola_data.store import layout
from lola_data.store import metadata as md
from lola_data.store import stats as st
from lola_data.store.atomic import FileLock, clear_trash, exchange_dirs, fsync_tree, recover_swap, remove_tree
from lola_data.store.crash_points import crash_point
from lola_data.store.features import FeatureSet
from lola_data.store.staging import StagedEpisode, list_staged, remove_dead_temporaries
from lola_data.store.video import VideoEncoding, concat_segments, stream_facts

MB = 1024 * 1024


@dataclass(frozen=True)
class DatasetSchema:
    """What every writer of one dataset must agree on, fixed by the first one."""

    fps: int
    features: FeatureSet
    robot_type: str | None = None
    video: VideoEncoding = field(default_factory=VideoEncoding)
    chunks_size: int = layout.DEFAULT_CHUNK_SIZE
    data_file_mb: float = layout.DEFAULT_DATA_FILE_SIZE_IN_MB
    video_file_mb: float = layout.DEFAULT_VIDEO_FILE_SIZE_IN_MB
    source: dict = field(default_factory=dict)  # provenance, written to lola/source.json
    tasks: tuple[str, ...] = ()  # task strings fixed before the first seal, in index order (kept from a source)

    def to_json(self) -> dict:
        return {"fps": self.fps, "features": {f.key: f.to_json() for f in self.features.user},
                "robot_type": self.robot_type, "video": self.video.__dict__, "chunks_size": self.chunks_size,
                "data_file_mb": self.data_file_mb, "video_file_mb": self.video_file_mb, "source": self.source,
                "tasks": list(self.tasks)}

    @classmethod
    def from_json(cls, d: dict) -> "DatasetSchema":
        return cls(d["fps"], FeatureSet.from_dict(d["features"]), d.get("robot_type"), VideoEncoding(**d["video"]),
                   d["chunks_size"], d["data_file_mb"], d["video_file_mb"], d.get("source", {}), tuple(d.get("tasks", ())))


@dataclass
class _Snapshot:
    """What a seal needs to know about the current dataset (empty if there is none)."""

    features: FeatureSet
    total_episodes: int = 0
    total_frames: int = 0
    tasks: list[str] = field(default_factory=list)
    global_stats: dict = field(default_factory=dict)
    last_file: dict[str, tuple[int, int]] = field(default_factory=dict)  # "data"/video key/"meta"/"ledger"
    sealed_keys: set[str] = field(default_factory=set)

    @classmethod
    def read(cls, root: Path, schema: DatasetSchema) -> "_Snapshot":
        if not (root / layout.INFO_PATH).exists():
            return cls(schema.features, tasks=list(schema.tasks))
        info = md.read_info(root)
        snap = cls(FeatureSet.from_dict(info["features"]), info["total_episodes"], info["total_frames"],
                   md.read_tasks(root), md.read_stats(root))
        eps = md.read_episodes(root)
        pairs = {"data": ("data/chunk_index", "data/file_index")}
        pairs.update({k: (f"videos/{k}/chunk_index", f"videos/{k}/file_index") for k in snap.features.video_keys})
        for name, (c, f) in pairs.items():
            snap.last_file[name] = max(zip(eps.column(c).to_pylist(), eps.column(f).to_pylist()))
        snap.last_file["meta"] = _last_index(root / "meta" / "episodes")
        snap.last_file["ledger"] = _last_index(root / layout.SIDECAR_DIR / "episodes")
        snap.sealed_keys = set(read_ledger(root).values())
        return snap


def _last_index(folder: Path) -> tuple[int, int]:
    found = [(int(p.parent.name.split("-")[1]), int(p.stem.split("-")[1])) for p in folder.glob("chunk-*/file-*.parquet")]
    return max(found) if found else (0, -1)


def read_ledger(root: Path) -> dict[int, str]:
    """episode_index -> source key, from the sidecar."""
    out: dict[int, str] = {}
    for path in sorted((root / layout.SIDECAR_DIR / "episodes").glob("*/*.parquet")):
        t = pq.read_table(path)
        out.update(zip(t.column("episode_index").to_pylist(), t.column("key").to_pylist()))
    return out


class _FileCursor:
    """Hands out (chunk, file) slots, moving to a new file when the size cap would be passed."""

    def __init__(self, last: tuple[int, int], cap_bytes: float, chunks_size: int):
        self.chunks_size = chunks_size
        self.slot = layout.next_file(*last, chunks_size)
        self.cap, self.used, self.frames = cap_bytes, 0, 0
        self.groups: list[tuple[tuple[int, int], list[int]]] = [(self.slot, [])]

    def place(self, i: int, nbytes: int, length: int) -> tuple[tuple[int, int], int]:
        """Put item i here; returns its (chunk, file) and the frames before it in that file."""
        if self.groups[-1][1] and self.used + nbytes > self.cap:
            self.slot = layout.next_file(*self.slot, self.chunks_size)
            self.groups.append((self.slot, []))
            self.used, self.frames = 0, 0
        self.groups[-1][1].append(i)
        before = self.frames
        self.used += nbytes
        self.frames += length
        return self.slot, before


def _link_tree(src: Path, dst: Path) -> None:
    for dirpath, _dirs, files in os.walk(src):
        rel = Path(dirpath).relative_to(src)
        (dst / rel).mkdir(parents=True, exist_ok=True)
        for name in files:
            os.link(Path(dirpath) / name, dst / rel / name)


def _replace(path: Path, data: bytes) -> None:
    """Write a file of the new snapshot; unlink first so a hard-linked old file stays as it was."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.unlink(missing_ok=True)
    path.write_bytes(data)


def _data_table(ep: StagedEpisode, features: FeatureSet, episode_index: int, first_index: int,
                task_ids: dict[str, int], schema: pa.Schema) -> tuple[pa.Table, dict]:
    frames = ep.frames()
    n = frames.num_rows
    index = np.arange(first_index, first_index + n, dtype=np.int64)
    task_index = np.array([task_ids[t] for t in frames.column("task").to_pylist()], dtype=np.int64)
    cols = {f.key: frames.column(f.key) for f in features.column_features if f.key in frames.column_names}
    cols["episode_index"] = pa.array(np.full(n, episode_index, dtype=np.int64))
    cols["index"] = pa.array(index)
    cols["task_index"] = pa.array(task_index)
    table = pa.Table.from_arrays([cols[name] for name in schema.names], schema=schema)
    extra = {"episode_index": st.vector_stats(np.full(n, episode_index)), "index": st.vector_stats(index),
             "task_index": st.vector_stats(task_index)}
    return table, extra


def _video_info(features: FeatureSet, fresh: list[StagedEpisode], encoding: VideoEncoding) -> dict[str, dict]:
    infos = {}
    for key in features.video_keys:
        if features[key].info is None:
            infos[key] = {**stream_facts(fresh[0].video(key)), **encoding.info_fields(), "is_depth_map": False}
    return infos


def _write_new_files(nxt: Path, snap: _Snapshot, schema: DatasetSchema, fresh: list[StagedEpisode]) -> None:
    features = snap.features.with_video_info(_video_info(snap.features, fresh, schema.video))
    # Place every episode: data and each camera have their own files and counters.
    data_cur = _FileCursor(snap.last_file.get("data", (0, -1)), schema.data_file_mb * MB, schema.chunks_size)
    video_cur = {k: _FileCursor(snap.last_file.get(k, (0, -1)), schema.video_file_mb * MB, schema.chunks_size)
                 for k in features.video_keys}
    rows: list[dict] = []
    tasks = list(snap.tasks)
    task_ids = {t: i for i, t in enumerate(tasks)}
    first = snap.total_frames
    for i, ep in enumerate(fresh):
        for t in ep.tasks:
            if t not in task_ids:
                task_ids[t] = len(tasks)
                tasks.append(t)
        (dc, df), _ = data_cur.place(i, ep.nbytes["data"], ep.length)
        row = {"episode_index": snap.total_episodes + i, "tasks": ep.tasks, "length": ep.length,
               "data/chunk_index": dc, "data/file_index": df,
               "dataset_from_index": first, "dataset_to_index": first + ep.length}
        for k, cur in video_cur.items():
            (vc, vf), before = cur.place(i, ep.nbytes[k], ep.length)
            row.update({f"videos/{k}/chunk_index": vc, f"videos/{k}/file_index": vf,
                        f"videos/{k}/from_timestamp": before / schema.fps,
                        f"videos/{k}/to_timestamp": (before + ep.length) / schema.fps})
        first += ep.length
        rows.append(row)

    data_schema = features.data_schema()
    for (chunk, file), members in data_cur.groups:
        path = nxt / layout.DATA_PATH.format(chunk_index=chunk, file_index=file)
        path.parent.mkdir(parents=True, exist_ok=True)
        with pq.ParquetWriter(path, data_schema, compression="snappy") as w:
            for i in members:
                table, extra = _data_table(fresh[i], features, rows[i]["episode_index"],
                                           rows[i]["dataset_from_index"], task_ids, data_schema)
                w.write_table(table, row_group_size=max(1, table.num_rows))  # one row group per episode
                rows[i]["stats"] = {**fresh[i].stats(), **extra}
    for k, cur in video_cur.items():
        for (chunk, file), members in cur.groups:
            path = nxt / layout.VIDEO_PATH.format(video_key=k, chunk_index=chunk, file_index=file)
            path.parent.mkdir(parents=True, exist_ok=True)
            concat_segments([fresh[i].video(k) for i in members], [fresh[i].length for i in members], path, schema.fps)
    _write_metadata(nxt, snap, schema, features, fresh, rows, tasks, total_frames=first)


def _write_metadata(nxt: Path, snap: _Snapshot, schema: DatasetSchema, features: FeatureSet,
                    fresh: list[StagedEpisode], rows: list[dict], tasks: list[str], total_frames: int) -> None:
    """The new episodes file, ledger, stats, tasks, info and sidecar of the next snapshot."""
    meta_chunk, meta_file = layout.next_file(*snap.last_file.get("meta", (0, -1)), schema.chunks_size)
    for row in rows:
        row["meta/episodes/chunk_index"], row["meta/episodes/file_index"] = meta_chunk, meta_file
    ep_path = nxt / layout.EPISODES_PATH.format(chunk_index=meta_chunk, file_index=meta_file)
    ep_path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(md.episodes_table(features, rows), ep_path)

    ledger_slot = layout.next_file(*snap.last_file.get("ledger", (0, -1)), schema.chunks_size)
    ledger_path = nxt / layout.LEDGER_PATH.format(chunk_index=ledger_slot[0], file_index=ledger_slot[1])
    ledger_path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table({"episode_index": [r["episode_index"] for r in rows], "key": [e.key for e in fresh]}),
                   ledger_path)

    # Global stats: the old totals merged with the new episodes, LeRobot's way.
    merged = {}
    for f in features.all:
        if f.dtype == "string":
            continue
        parts = ([snap.global_stats[f.key]] if f.key in snap.global_stats else []) + [r["stats"][f.key] for r in rows]
        merged[f.key] = st.aggregate(parts)
    _replace(nxt / layout.STATS_PATH, json.dumps(st.to_json(merged), indent=4).encode())
    (nxt / layout.TASKS_PATH).unlink(missing_ok=True)  # hard-linked: never write through it
    md.write_tasks(nxt / layout.TASKS_PATH, tasks)
    total_episodes = snap.total_episodes + len(fresh)
    info = md.build_info(features, fps=schema.fps, robot_type=schema.robot_type, total_episodes=total_episodes,
                         total_frames=total_frames, total_tasks=len(tasks), chunks_size=schema.chunks_size,
                         data_mb=schema.data_file_mb, video_mb=schema.video_file_mb)
    _replace(nxt / layout.INFO_PATH, json.dumps(info, indent=4).encode())
    if not (nxt / layout.SOURCE_PATH).exists():
        _replace(nxt / layout.SOURCE_PATH, json.dumps(schema.source, indent=2).encode())
    seals = nxt / layout.SEALS_PATH
    old = seals.read_bytes() if seals.exists() else b""
    line = json.dumps({"time": time.time(), "episodes": len(fresh), "first_episode": snap.total_episodes,
                       "total_episodes": total_episodes}) + "\n"
    _replace(seals, old + line.encode())


def seal(store: Path, name: str, schema: DatasetSchema) -> int:
    """Commit every staged episode of `name` into the dataset; returns how many were added."""
    stage = layout.staging_dir(store, name)
    current = store / name
    nxt = layout.next_snapshot_dir(store, name)
    with FileLock(stage / ".lock"):
        crash_point("seal.locked")
        recover_swap(nxt, current)
        clear_trash(store)
        clear_trash(stage / "episodes")
        remove_tree(nxt)  # a seal that died before its exchange
        remove_dead_temporaries(stage)
        snap = _Snapshot.read(current, schema)
        staged = list_staged(stage, clear_incomplete=True)
        fresh = [e for e in staged if e.key not in snap.sealed_keys]
        for e in staged:
            if e.key in snap.sealed_keys:
                remove_tree(e.path)  # sealed by a run that died before cleaning up
        if not fresh:
            return 0
        schema.features.check_same(snap.features, str(current))
        if current.exists():
            _link_tree(current, nxt)
        else:
            nxt.mkdir(parents=True)
        _write_new_files(nxt, snap, schema, fresh)
        fsync_tree(nxt)
        crash_point("seal.before_exchange")
        exchange_dirs(nxt, current)
        crash_point("seal.exchanged")
        remove_tree(nxt)  # now the previous snapshot
        for e in fresh:
            remove_tree(e.path)
            crash_point("seal.cleanup")
        return len(fresh)
