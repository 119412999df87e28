"""Copy chosen episodes of store datasets into a new dataset through the store's writer.

Each episode's columns are read back (images decoded, so the writer re-derives stats and PNGs
losslessly), its cameras cut out of the concatenated mp4s by packet copy (the writer decodes
only the frames its image stats sample), and the episode is staged under a source key; the sidecar's per-episode `lola/*.jsonl` rows follow their keys.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lola_data.errors import StoreError
from lola_data.export import modality
from lola_data.store import DatasetReader, DatasetSchema, DatasetWriter, FeatureSet, VideoEncoding
from lola_data.store import layout
from lola_data.store.atomic import atomic_write, atomic_write_json
from lola_data.store.seal import read_ledger
from lola_data.store.staging import scratch_dir
from lola_data.store.video_copy import copy_episode, probe

KEEP_OUT = ("cache", "episodes", "seals.jsonl", "source.json", "edit.json")  # rebuilt, never copied


@dataclass(frozen=True)
class Part:
    """Episodes of one dataset to copy, and the prefix that keeps their keys apart from others'."""

    root: Path
    episodes: Sequence[int]
    key_prefix: str = ""


@dataclass
class CopyPlan:
    parts: list[Part]
    rename: Mapping[str, str] = field(default_factory=dict)  # feature key -> new key
    keep_tasks: bool = False  # keep the first dataset's task table (and so its task indices)


def schema_of(root: Path, plan: CopyPlan, edit: dict) -> DatasetSchema:
    r = DatasetReader(root)
    info = r.info
    feats = {plan.rename.get(f.key, f.key): f for f in r.features.user}
    features = FeatureSet.from_dict({k: {**f.to_json()} for k, f in feats.items()})
    src = root / layout.SOURCE_PATH
    source = json.loads(src.read_text()) if src.exists() else {}
    source["edits"] = list(source.get("edits", [])) + [edit]
    return DatasetSchema(fps=r.fps, features=features, robot_type=info.get("robot_type"), video=VideoEncoding(),
                         chunks_size=info["chunks_size"], data_file_mb=info["data_files_size_in_mb"],
                         video_file_mb=info["video_files_size_in_mb"], source=source,
                         tasks=tuple(r.tasks) if plan.keep_tasks else ())


def check_same_schema(roots: Sequence[Path]) -> None:
    """Same fps and features, and per camera one stream format: episodes of several datasets are
    joined into one mp4 by packet copy, which only works for identical streams."""
    first = DatasetReader(roots[0])
    formats = {k: probe(first.video_path(0, k)) for k in first.features.video_keys}
    for root in roots[1:]:
        other = DatasetReader(root)
        if other.fps != first.fps:
            raise StoreError(f"{root}: fps {other.fps}, {roots[0]} has {first.fps} (merge needs one rate)")
        first.features.check_same(other.features, str(root))
        for key, fmt in formats.items():
            got = probe(other.video_path(0, key))
            if got != fmt:
                raise StoreError(f"{root}: {key} is {got.codec} {got.width}x{got.height} with other codec settings than "
                                 f"in {roots[0]} ({fmt.codec} {fmt.width}x{fmt.height}); re-encode one first "
                                 "(`lola-data convert lerobot STORE/<dataset> --out STORE --reencode --name NEW`)")


def _episode(r: DatasetReader, e: int, rename: Mapping[str, str], work: Path) -> tuple[dict, list[str], dict]:
    ep = r.episode(e)
    cols = r.frames(e)
    columns = {rename.get(f.key, f.key): cols[f.key] for f in r.features.user if not f.is_video}
    tasks = [r.tasks[int(t)] for t in cols["task_index"]]
    ts = np.arange(ep.length, dtype=np.float64) / r.fps
    segments = {}
    for key in r.features.video_keys:
        seg = work / f"{key}.mp4"
        copy_episode(r.video_path(e, key), ep.row[f"videos/{key}/from_timestamp"], ts, r.fps, seg)
        segments[rename.get(key, key)] = seg
    return columns, tasks, segments


def _sidecar_rows(root: Path, keys: Mapping[str, str]) -> dict[str, list[str]]:
    """Per-episode jsonl files of the sidecar, rows of the kept keys, renamed to their new keys."""
    out: dict[str, list[str]] = {}
    for path in sorted((root / layout.SIDECAR_DIR).glob("*.jsonl")):
        if path.name in KEEP_OUT:
            continue
        rows = out.setdefault(path.name, [])
        for line in path.read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                if row.get("key") in keys:
                    rows.append(json.dumps({**row, "key": keys[row["key"]]}))
    return out


def copy_episodes(plan: CopyPlan, store: Path, name: str, schema: DatasetSchema,
                  progress: Callable[[int], None] | None = None) -> int:
    """Write `name` in `store` from the plan's episodes, in order; returns the episodes copied."""
    sidecar: dict[str, list[str]] = {}
    copied = 0
    with DatasetWriter(store, name, schema) as w:
        for part in plan.parts:
            r = DatasetReader(part.root)
            ledger = read_ledger(part.root)
            new_keys = {ledger[e]: f"{part.key_prefix}{ledger[e]}" for e in part.episodes}
            for key, rows in _sidecar_rows(part.root, new_keys).items():
                sidecar.setdefault(key, []).extend(rows)
            for e in part.episodes:
                key = new_keys[ledger[e]]
                if w.done(key):
                    continue
                with scratch_dir(store, name) as tmp:
                    columns, tasks, segments = _episode(r, e, plan.rename, Path(tmp))
                    w.add_episode(key, columns, tasks, segments=segments)
                copied += 1
                if progress:
                    progress(1)
            r.close()
    root = store / name
    for filename, rows in sidecar.items():
        path = root / layout.SIDECAR_DIR / filename
        path.unlink(missing_ok=True)  # hard-linked into earlier snapshots: never write through it
        atomic_write(path, "".join(r + "\n" for r in sorted(rows, key=lambda x: json.loads(x)["key"])).encode())
    for extra in (plan.parts[0].root / layout.SIDECAR_DIR).iterdir():
        if extra.is_file() and extra.suffix != ".jsonl" and extra.name not in KEEP_OUT:
            if extra.name == modality.KEPT_FILE and plan.rename:  # GR00T's file names the renamed camera
                atomic_write_json(root / layout.SIDECAR_DIR / extra.name,
                                  modality.renamed(json.loads(extra.read_text()), plan.rename))
                continue
            shutil.copyfile(extra, root / layout.SIDECAR_DIR / extra.name)
    return copied
