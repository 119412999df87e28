"""GR00T's `meta/modality.json` (named slices of state and action, the cameras, the annotation
columns) kept in the dataset's `lola/modality.json`, for `export` to write back.

It is kept with every `original_key` renamed to the store's key (a camera's view may differ
from its source name), and without the entries of features the conversion dropped (each such
removal is a report note). The alternative, deriving it again from the features' `names` at
export, loses the source's own slice names (`left_arm`, `left_hand`) and annotation columns.
"""

from __future__ import annotations

import json
from pathlib import Path

from converters.lerobot.source import SourceError
from lola_data.export.modality import KEPT_FILE, entry_key
from lola_data.store import layout
from lola_data.store.atomic import atomic_write_json

SOURCE_FILE = "meta/modality.json"


def read_modality(root: Path) -> dict | None:
    """The source's modality.json, checked to be `{section: {name: {...}}}`; None without one."""
    path = root / SOURCE_FILE
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SourceError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict) or not all(
            isinstance(sec, dict) and all(isinstance(e, dict) for e in sec.values()) for sec in data.values()):
        raise SourceError(f"{path}: expected {{section: {{name: {{...}}}}}} (GR00T's modality.json)")
    return data


def for_store(modality: dict, store_key: dict[str, str]) -> tuple[dict, list[str]]:
    """`store_key`: source key -> store key of every kept feature. Returns (renamed modality, notes)."""
    out, notes = {}, []
    for section, entries in modality.items():
        out[section] = {}
        for name, entry in entries.items():
            key = entry_key(section, name, entry)
            if key not in store_key:
                notes.append(f"modality.json: {section}.{name} left out ({key} is not kept)")
                continue
            out[section][name] = entry if store_key[key] == key else {**entry, "original_key": store_key[key]}
    return out, notes


def keep(store: Path, name: str, modality: dict) -> None:
    atomic_write_json(store / name / layout.SIDECAR_DIR / KEPT_FILE, modality)
