"""The `meta/` files of a LeRobot v3.0 dataset: info.json, tasks.parquet, stats.json and the
episodes table, read and written with the exact keys, column order and Arrow types that
LeRobot 0.6.1 itself produces.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lola_data.errors import StoreError
from lola_data.store import layout
from lola_data.store import stats as st
from lola_data.store.features import FeatureSet


def build_info(features: FeatureSet, *, fps: int, robot_type: str | None, total_episodes: int,
               total_frames: int, total_tasks: int, chunks_size: int, data_mb: int, video_mb: int) -> dict:
    """info.json, keys in the order LeRobot 0.6.1 writes them."""
    return {
        "codebase_version": layout.CODEBASE_VERSION,
        "fps": int(fps),
        "features": features.to_json(),
        "total_episodes": total_episodes,
        "total_frames": total_frames,
        "total_tasks": total_tasks,
        "chunks_size": chunks_size,
        "data_files_size_in_mb": data_mb,
        "video_files_size_in_mb": video_mb,
        "data_path": layout.DATA_PATH,
        "video_path": layout.VIDEO_PATH if features.video_keys else None,
        "robot_type": robot_type,
        "splits": {"train": f"0:{total_episodes}"},
    }


def read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError as exc:
        raise StoreError(f"{path}: missing") from exc
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise StoreError(f"{path}: not valid JSON ({exc})") from exc


def read_info(root: Path) -> dict:
    info = read_json(root / layout.INFO_PATH)
    version = info.get("codebase_version")
    if version != layout.CODEBASE_VERSION:
        hint = (f"; `lola-data convert lerobot {root} --out NEW_STORE` converts it to v3.0"
                if str(version).startswith("v2.") else "")
        raise StoreError(f"{root / layout.INFO_PATH}: codebase_version {version!r}, expected 'v3.0'{hint}")
    return info


# --- tasks.parquet: pandas-style, the task string is the index --------------------------------

_TASKS_PANDAS_META = {
    "index_columns": ["task"],
    "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object",
                        "metadata": {"encoding": "UTF-8"}}],
    "columns": [
        {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64", "metadata": None},
        {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": None},
    ],
    "attributes": {},
    "creator": {"library": "pyarrow", "version": pa.__version__},
    "pandas_version": "2.3.3",
}


def write_tasks(path: Path, tasks: Sequence[str]) -> None:
    schema = pa.schema([("task_index", pa.int64()), ("task", pa.string())],
                       metadata={"pandas": json.dumps(_TASKS_PANDAS_META)})
    table = pa.table({"task_index": np.arange(len(tasks), dtype=np.int64), "task": list(tasks)}, schema=schema)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path)


def read_tasks(root: Path) -> list[str]:
    path = root / layout.TASKS_PATH
    try:
        table = pq.read_table(path)
    except (FileNotFoundError, pa.ArrowInvalid, OSError) as exc:
        raise StoreError(f"{path}: cannot read ({exc})") from exc
    pairs = sorted(zip(table.column("task_index").to_pylist(), table.column("task").to_pylist()))
    if [i for i, _ in pairs] != list(range(len(pairs))):
        raise StoreError(f"{path}: task_index is not 0..{len(pairs) - 1}")
    return [t for _, t in pairs]


# --- the episodes table ------------------------------------------------------------------------

def _list_type(ndim: int, leaf: pa.DataType) -> pa.DataType:
    t = leaf
    for _ in range(ndim):
        t = pa.list_(pa.field("element", t))
    return t


def episodes_schema(features: FeatureSet) -> pa.Schema:
    fields = [("episode_index", pa.int64()), ("tasks", _list_type(1, pa.string())), ("length", pa.int64()),
              ("data/chunk_index", pa.int64()), ("data/file_index", pa.int64()),
              ("dataset_from_index", pa.int64()), ("dataset_to_index", pa.int64())]
    for key in features.video_keys:
        fields += [(f"videos/{key}/chunk_index", pa.int64()), (f"videos/{key}/file_index", pa.int64()),
                   (f"videos/{key}/from_timestamp", pa.float64()), (f"videos/{key}/to_timestamp", pa.float64())]
    for f in features.all:
        if f.dtype == "string":
            continue
        ndim = 3 if f.is_visual else 1
        for s in st.STAT_KEYS:
            leaf = pa.int64() if s == "count" else pa.float64()
            fields.append((f"stats/{f.key}/{s}", _list_type(1 if s == "count" else ndim, leaf)))
    fields += [("meta/episodes/chunk_index", pa.int64()), ("meta/episodes/file_index", pa.int64())]
    return pa.schema(fields)


def episodes_table(features: FeatureSet, rows: Sequence[Mapping]) -> pa.Table:
    """rows: dicts with the plain columns and a `stats` entry {feature: Stats}."""
    schema = episodes_schema(features)
    columns: dict[str, list] = {name: [] for name in schema.names}
    for row in rows:
        for name in schema.names:
            if name.startswith("stats/"):
                _, key, stat = name.split("/")
                columns[name].append(np.asarray(row["stats"][key][stat]).tolist())
            else:
                columns[name].append(row[name])
    return pa.table(columns, schema=schema)


def episode_files(root: Path) -> list[Path]:
    return sorted((root / "meta" / "episodes").glob("*/*.parquet"))


def read_episodes(root: Path, with_stats: bool = False) -> pa.Table:
    """Every episode row of a dataset, sorted by episode_index."""
    files = episode_files(root)
    if not files:
        raise StoreError(f"{root / 'meta' / 'episodes'}: no episode files")
    tables = []
    for path in files:
        try:
            pf = pq.ParquetFile(path)
            names = [n for n in pf.schema_arrow.names if with_stats or not n.startswith("stats/")]
            tables.append(pf.read(columns=names))
        except (pa.ArrowInvalid, OSError) as exc:
            raise StoreError(f"{path}: cannot read ({exc})") from exc
    table = pa.concat_tables(tables, promote_options="permissive")
    return table.sort_by("episode_index")


def stats_from_row(row: Mapping, keys: Sequence[str]) -> dict[str, st.Stats]:
    out: dict[str, st.Stats] = {}
    for key in keys:
        out[key] = {s: np.asarray(row[f"stats/{key}/{s}"], dtype=np.int64 if s == "count" else np.float64)
                    for s in st.STAT_KEYS if f"stats/{key}/{s}" in row}
    return out


def read_stats(root: Path) -> dict[str, st.Stats]:
    return st.from_json(read_json(root / layout.STATS_PATH))
