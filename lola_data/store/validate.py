"""`lola-data validate`: check every invariant of the LeRobot v3.0 datasets in a store and name
the first violation (file, episode, feature). Read-only, except the sampling cache's memo of source
files verified by content under new times (lola_data/cache/freshness.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lola_data.errors import StoreError, ValidationError
from lola_data.store import layout
from lola_data.store import metadata as md
from lola_data.store.features import VISUAL_NAMES, FeatureSet
from lola_data.store.stats import STAT_KEYS
from lola_data.store.video import count_frames

INFO_KEYS = ("codebase_version", "fps", "features", "total_episodes", "total_frames", "total_tasks",
             "chunks_size", "data_files_size_in_mb", "video_files_size_in_mb", "data_path", "video_path", "splits")


def _fail(where: Path | str, problem: str) -> None:
    raise ValidationError(f"{where}: {problem}")


def _check_info(root: Path) -> tuple[dict, FeatureSet]:
    info = md.read_info(root)
    path = root / layout.INFO_PATH
    for key in INFO_KEYS:
        if key not in info:
            _fail(path, f"missing key {key!r}")
    if not isinstance(info["fps"], int) or info["fps"] <= 0:
        _fail(path, f"fps must be a positive integer, got {info['fps']!r}")
    features = FeatureSet.from_dict(info["features"])
    for key in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        if key not in info["features"]:
            _fail(path, f"default feature {key!r} is not declared")
    for f in features.user:
        if f.is_visual and f.names != VISUAL_NAMES:
            _fail(path, f"feature {f.key!r}: visual names must be {VISUAL_NAMES}")
        if f.is_video and not f.info:
            _fail(path, f"feature {f.key!r}: video feature without an info block")
    if info["splits"].get("train") != f"0:{info['total_episodes']}":
        _fail(path, f"splits.train is {info['splits'].get('train')!r}, expected '0:{info['total_episodes']}'")
    return info, features


def _check_episodes(root: Path, info: dict, features: FeatureSet, tasks: list[str]) -> pa.Table:
    eps = md.read_episodes(root, with_stats=True)
    where = root / "meta" / "episodes"
    n = eps.num_rows
    if n != info["total_episodes"]:
        _fail(where, f"{n} episode rows, info.json says total_episodes={info['total_episodes']}")
    idx = eps.column("episode_index").to_numpy()
    if not np.array_equal(idx, np.arange(n)):
        bad = int(np.nonzero(idx != np.arange(n))[0][0])
        _fail(where, f"episode_index is not contiguous: row {bad} has {idx[bad]}")
    lengths = eps.column("length").to_numpy()
    start = eps.column("dataset_from_index").to_numpy()
    end = eps.column("dataset_to_index").to_numpy()
    for e in range(n):
        expect_start = 0 if e == 0 else end[e - 1]
        if start[e] != expect_start or end[e] - start[e] != lengths[e] or lengths[e] <= 0:
            _fail(where, f"episode {e}: dataset_from/to_index {start[e]}..{end[e]} do not follow "
                         f"{expect_start} with length {lengths[e]}")
    if lengths.sum() != info["total_frames"]:
        _fail(where, f"episode lengths sum to {lengths.sum()}, info.json says total_frames={info['total_frames']}")
    task_set = set(tasks)
    for e, ep_tasks in enumerate(eps.column("tasks").to_pylist()):
        missing = [t for t in ep_tasks if t not in task_set]
        if missing:
            _fail(where, f"episode {e}: task {missing[0]!r} is not in tasks.parquet")
    names = set(eps.column_names)
    for f in features.all:
        if f.dtype == "string":
            continue
        for s in STAT_KEYS:
            col = f"stats/{f.key}/{s}"
            if col not in names:
                _fail(where, f"per-episode stats column {col!r} is missing")
    return eps


def _check_data(root: Path, info: dict, features: FeatureSet, eps: pa.Table, num_tasks: int) -> None:
    fps = info["fps"]
    rows = eps.select(["episode_index", "length", "data/chunk_index", "data/file_index", "dataset_from_index"]).to_pylist()
    by_file: dict[tuple[int, int], list[dict]] = {}
    for r in rows:
        by_file.setdefault((r["data/chunk_index"], r["data/file_index"]), []).append(r)
    expected_cols = [f.key for f in features.column_features]
    for (chunk, file), members in sorted(by_file.items()):
        path = root / info["data_path"].format(chunk_index=chunk, file_index=file)
        if not path.exists():
            _fail(path, f"missing (episode {members[0]['episode_index']} points to it)")
        try:
            table = pq.read_table(path, columns=["timestamp", "frame_index", "episode_index", "index", "task_index"])
            cols = pq.read_schema(path).names
        except (pa.ArrowInvalid, OSError) as exc:
            _fail(path, f"cannot read ({exc})")
        if cols != expected_cols:
            _fail(path, f"columns {cols} differ from the features {expected_cols}")
        ep_col = table.column("episode_index").to_numpy()
        index = table.column("index").to_numpy()
        frame_index = table.column("frame_index").to_numpy()
        ts = table.column("timestamp").to_numpy()
        task_index = table.column("task_index").to_numpy()
        for r in members:
            e = r["episode_index"]
            sel = np.nonzero(ep_col == e)[0]
            if len(sel) != r["length"]:
                _fail(path, f"episode {e}: {len(sel)} rows, episodes table says length {r['length']}")
            if not np.array_equal(index[sel], np.arange(r["dataset_from_index"], r["dataset_from_index"] + r["length"])):
                _fail(path, f"episode {e}: global index is not {r['dataset_from_index']}.. contiguous")
            if not np.array_equal(frame_index[sel], np.arange(r["length"])):
                _fail(path, f"episode {e}: frame_index is not 0..{r['length'] - 1}")
            if not np.allclose(ts[sel], (np.arange(r["length"]) / fps).astype(np.float32), atol=1e-4, rtol=0):
                _fail(path, f"episode {e}: timestamp != frame_index / fps")
            bad = (task_index[sel] < 0) | (task_index[sel] >= num_tasks)
            if bad.any():
                _fail(path, f"episode {e}, frame {int(np.nonzero(bad)[0][0])}: task_index outside 0..{num_tasks - 1}")
        known = {r["episode_index"] for r in members}
        stray = set(np.unique(ep_col).tolist()) - known
        if stray:
            _fail(path, f"rows of episode {min(stray)} that the episodes table does not place in this file")


def _check_videos(root: Path, info: dict, features: FeatureSet, eps: pa.Table) -> None:
    fps = info["fps"]
    for key in features.video_keys:
        cols = ["episode_index", "length", f"videos/{key}/chunk_index", f"videos/{key}/file_index",
                f"videos/{key}/from_timestamp", f"videos/{key}/to_timestamp"]
        by_file: dict[tuple[int, int], list[dict]] = {}
        for r in eps.select(cols).to_pylist():
            by_file.setdefault((r[cols[2]], r[cols[3]]), []).append(r)
        for (chunk, file), members in sorted(by_file.items()):
            path = root / info["video_path"].format(video_key=key, chunk_index=chunk, file_index=file)
            if not path.exists():
                _fail(path, f"missing (episode {members[0]['episode_index']} points to it)")
            t = 0.0
            for r in sorted(members, key=lambda r: r[cols[4]]):
                e, start, stop = r["episode_index"], r[cols[4]], r[cols[5]]
                if abs(start - t) > 1e-6 or abs((stop - start) - r["length"] / fps) > 1e-6:
                    _fail(path, f"episode {e}: from/to_timestamp {start:.4f}..{stop:.4f} do not follow {t:.4f} "
                                f"with {r['length']} frames at {fps} fps")
                t = stop
            try:
                frames, duration = count_frames(path)
            except Exception as exc:  # PyAV raises many kinds on a broken file
                _fail(path, f"cannot read video ({exc})")
            total = sum(r["length"] for r in members)
            if frames != total:
                _fail(path, f"{frames} video frames, the episodes in it have {total}")
            if abs(duration - total / fps) > 1.0 / fps / 2:
                _fail(path, f"video lasts {duration:.4f}s, the episodes in it {total / fps:.4f}s")


def _check_stats(root: Path, features: FeatureSet) -> None:
    path = root / layout.STATS_PATH
    stats = md.read_json(path)
    for f in features.all:
        if f.dtype == "string":
            continue
        if f.key not in stats:
            _fail(path, f"no stats for feature {f.key!r}")
        for s in STAT_KEYS:
            if s not in stats[f.key]:
                _fail(path, f"feature {f.key!r} lacks stat {s!r}")
            value = np.asarray(stats[f.key][s], dtype=np.float64)
            if not np.all(np.isfinite(value)):
                _fail(path, f"feature {f.key!r}, stat {s!r} is not finite")
            if f.is_visual and s != "count" and value.shape != (3, 1, 1):
                _fail(path, f"feature {f.key!r}, stat {s!r} has shape {list(value.shape)}, expected [3, 1, 1]")


def _check_cache(root: Path, deep: bool) -> str:
    from lola_data.cache.check import cache_state  # the cache is built on the store, not part of it

    state, problem = cache_state(root, deep=deep)
    if problem:
        _fail(root / "lola" / "cache", problem)
    return state


def validate_dataset(root: Path, *, deep: bool = False) -> dict:
    """Raise ValidationError naming the first violated invariant; return a small summary.

    The sampling cache, where there is one, must be fresh and undamaged (`deep`: every source file
    read against its CRC, every byte of the cache against its checksums; lola_data/cache/check.py)."""
    try:
        info, features = _check_info(root)
        tasks = md.read_tasks(root)
        if len(tasks) != info["total_tasks"]:
            _fail(root / layout.TASKS_PATH, f"{len(tasks)} tasks, info.json says total_tasks={info['total_tasks']}")
        eps = _check_episodes(root, info, features, tasks)
        _check_data(root, info, features, eps, len(tasks))
        _check_videos(root, info, features, eps)
        _check_stats(root, features)
        cache = _check_cache(root, deep)
    except ValidationError:
        raise
    except StoreError as exc:
        raise ValidationError(str(exc)) from exc
    return {"episodes": info["total_episodes"], "frames": info["total_frames"], "tasks": len(tasks), "cache": cache}


def validate_store(root: Path, *, deep: bool = False) -> dict[str, dict]:
    from lola_data.store.reader import Store

    store = Store(root)
    names = store.dataset_names()
    if not names:
        raise ValidationError(f"{root}: no datasets (no */meta/info.json)")
    return {name: validate_dataset(root / name, deep=deep) for name in names}
