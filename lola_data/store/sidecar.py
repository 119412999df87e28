"""Per-episode metadata a converter keeps beside the LeRobot part (`lola/<file>.jsonl`, one JSON
line per episode key): staged with the episode, merged under the dataset's seal lock."""

from __future__ import annotations

import json
from pathlib import Path

from lola_data.store import layout
from lola_data.store.atomic import FileLock, atomic_write, atomic_write_json


def _staged(store: Path, name: str, key: str) -> Path:
    return layout.staging_dir(store, name) / "meta" / (key.replace("/", "__") + ".json")


def stage_meta(store: Path, name: str, key: str, meta: dict) -> None:
    """Stage before the episode itself, so a staged episode always has its metadata."""
    path = _staged(store, name, key)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(path, {"key": key, **meta})


def discard_meta(store: Path, name: str, key: str) -> None:
    _staged(store, name, key).unlink(missing_ok=True)


def merge_meta(store: Path, name: str, filename: str) -> None:
    """Fold staged metadata of sealed episodes into `STORE/<name>/lola/<filename>`."""
    stage = layout.staging_dir(store, name)
    staged = sorted((stage / "meta").glob("*.json")) if (stage / "meta").is_dir() else []
    root = store / name
    if not staged or not (root / layout.INFO_PATH).exists():
        return
    with FileLock(stage / ".lock"):
        path = root / layout.SIDECAR_DIR / filename
        rows = {}
        if path.exists():
            rows = {json.loads(line)["key"]: line for line in path.read_text().splitlines() if line}
        for p in staged:
            row = json.loads(p.read_text())
            rows[row["key"]] = json.dumps(row)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.unlink(missing_ok=True)  # hard-linked into earlier snapshots: never write through it
        atomic_write(path, ("\n".join(rows[k] for k in sorted(rows)) + "\n").encode())
        for p in staged:
            p.unlink()
