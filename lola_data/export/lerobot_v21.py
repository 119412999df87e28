"""`lola-data export STORE/<dataset> --format lerobot-v2.1 --out DIR`.

Writes the dataset as LeRobot v2.1 lays it out: one parquet per episode
(`data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet`, 1000 episodes per chunk),
one mp4 per episode and camera (cut out of our concatenated files by packet copy, timestamps
from 0), `meta/info.json` (v2.1 keys: `total_chunks`, `total_videos`), `meta/episodes.jsonl`,
`meta/tasks.jsonl`, `meta/episodes_stats.jsonl` (our per-episode stats, image stats
included), `meta/stats.json`, and GR00T's `meta/modality.json` (the source's own when the
dataset kept one in `lola/`). The folder is built beside DIR and renamed into place, so DIR is
complete or absent.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lola_data.errors import StoreError
from lola_data.export.modality import for_export
from lola_data.store import metadata as md
from lola_data.store.atomic import fsync_tree
from lola_data.store.reader import DatasetReader
from lola_data.store.video_copy import copy_episode

V21 = "v2.1"
CHUNK = 1000
DATA_PATH = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
VIDEO_PATH = "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4"


def _info(r: DatasetReader) -> dict:
    features = {}
    for key, spec in r.info["features"].items():
        spec = {k: v for k, v in spec.items() if k != "fps"}
        if "info" in spec:  # v2.1 spells the depth flag with its prefix
            spec["info"] = {("video.is_depth_map" if k == "is_depth_map" else k): v for k, v in spec["info"].items()}
        features[key] = spec
    n = r.num_episodes
    videos = r.features.video_keys
    return {"codebase_version": V21, "robot_type": r.info.get("robot_type"), "total_episodes": n,
            "total_frames": r.num_frames, "total_tasks": len(r.tasks), "total_videos": n * len(videos),
            "total_chunks": max(1, -(-n // CHUNK)), "chunks_size": CHUNK, "fps": r.fps,
            "splits": {"train": f"0:{n}"}, "data_path": DATA_PATH, "video_path": VIDEO_PATH if videos else None,
            "features": features}


def _v21_schema(schema: pa.Schema) -> pa.Schema:
    """HF metadata as datasets 3.x wrote it for v2.1 (`Sequence`), which datasets 4.x also reads."""
    hf = json.loads(schema.metadata[b"huggingface"])
    for spec in hf["info"]["features"].values():
        if spec.get("_type") == "List":
            spec["_type"] = "Sequence"
    return schema.with_metadata({"huggingface": json.dumps(hf)})


def _episode_table(r: DatasetReader, e: int) -> pa.Table:
    ep = r.episode(e)
    path = r.root / r.info["data_path"].format(chunk_index=ep.row["data/chunk_index"],
                                               file_index=ep.row["data/file_index"])
    table = pq.read_table(path, filters=[("episode_index", "==", e)])
    return table.sort_by("frame_index")


def _jsonl(path: Path, rows: list[dict]) -> None:
    path.write_text("".join(json.dumps(row) + "\n" for row in rows))


def _stats_json(stats: dict) -> dict:
    return {k: {s: np.asarray(v).tolist() for s, v in st.items()} for k, st in stats.items()}


def export_lerobot_v21(dataset: str | Path, out: str | Path) -> dict:
    dataset, out = Path(dataset), Path(out)
    if out.exists():
        raise StoreError(f"{out}: already exists (export writes a new folder)")
    r = DatasetReader(dataset)
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "meta").mkdir(parents=True)
    try:
        episodes, stats_rows = [], []
        stat_keys = [f.key for f in r.features.all if f.dtype != "string"]
        for e in range(r.num_episodes):
            ep = r.episode(e)
            chunk = e // CHUNK
            table = _episode_table(r, e)
            path = tmp / DATA_PATH.format(episode_chunk=chunk, episode_index=e)
            path.parent.mkdir(parents=True, exist_ok=True)
            pq.write_table(table.cast(_v21_schema(table.schema)), path)
            ts = table.column("timestamp").to_numpy().astype(np.float64)
            for key in r.features.video_keys:
                dst = tmp / VIDEO_PATH.format(episode_chunk=chunk, video_key=key, episode_index=e)
                dst.parent.mkdir(parents=True, exist_ok=True)
                copy_episode(r.video_path(e, key), ep.row[f"videos/{key}/from_timestamp"], ts, r.fps, dst)
            episodes.append({"episode_index": e, "tasks": ep.tasks, "length": ep.length})
            stats_rows.append({"episode_index": e, "stats": _stats_json(r.episode_stats(e))})
            missing = [k for k in stat_keys if not stats_rows[-1]["stats"].get(k)]  # an absent key reads as {}
            if missing:
                raise StoreError(f"{dataset}: episode {e} has no stats for {missing[0]!r}")
        meta = tmp / "meta"
        (meta / "info.json").write_text(json.dumps(_info(r), indent=4))
        _jsonl(meta / "episodes.jsonl", episodes)
        _jsonl(meta / "tasks.jsonl", [{"task_index": i, "task": t} for i, t in enumerate(r.tasks)])
        _jsonl(meta / "episodes_stats.jsonl", stats_rows)
        (meta / "stats.json").write_text(json.dumps(_stats_json(md.read_stats(dataset)), indent=4))
        (meta / "modality.json").write_text(json.dumps(for_export(dataset, r.features), indent=4))
        fsync_tree(tmp)
        os.rename(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        r.close()
    return {"out": str(out), "episodes": r.num_episodes, "frames": r.num_frames,
            "videos": r.num_episodes * len(r.features.video_keys)}
