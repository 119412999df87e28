"""GR00T's `meta/modality.json`: named slices of `observation.state` and `action`, the video
keys, and the task annotation, derived from the features' `names`.

Consecutive dimensions whose names share a stem form one slice named by it. The stem drops a
trailing index or axis: `joint_1..joint_7` -> `joint`; `ee_x, ee_y, ee_z` -> `ee_pos`;
`ee_qx..ee_qw` -> `ee_quat`; `delta_ee_roll..yaw` -> `delta_ee_rot` (an axis alone keeps its
name: `wrist_roll`); `shoulder_pan.pos` -> `shoulder_pan`. A feature without names is one
slice named after it.

A dataset converted from a GR00T set keeps the source's own file in `lola/modality.json`
(`convert lerobot`, in the store's keys; `edit rename-view` renames them with the view);
`for_export` writes that back instead, after checking that every feature it names is still in
the dataset.
"""

from __future__ import annotations

import json
import re

from pathlib import Path

from lola_data.errors import StoreError
from lola_data.store import layout
from lola_data.store.features import FeatureSet

KEPT_FILE = "modality.json"  # under the dataset's lola/
INDEX_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")

_AXIS = {"x": "pos", "y": "pos", "z": "pos", "qx": "quat", "qy": "quat", "qz": "quat", "qw": "quat",
         "roll": "rot", "pitch": "rot", "yaw": "rot"}


def stem(name: str) -> str:
    name = name.split(".")[0] or name
    m = re.fullmatch(r"(.+?)[_-]?(\d+)", name)
    if m:
        return m.group(1)
    head, _, tail = name.rpartition("_")
    if head and tail.lower() in _AXIS:
        return f"{head}_{_AXIS[tail.lower()]}"
    return name


def slices(names: list[str] | None, dim: int, default: str) -> dict[str, dict]:
    if not names:
        return {default: {"start": 0, "end": dim}}
    out: dict[str, dict] = {}
    start = 0
    for i in range(1, dim + 1):
        if i == dim or stem(names[i]) != stem(names[start]):
            base = stem(names[start]) if i - start > 1 else names[start].split(".")[0] or names[start]
            key, n = base, 2
            while key in out:
                key, n = f"{base}_{n}", n + 1
            out[key] = {"start": start, "end": i}
            start = i
    return out


def modality(features: FeatureSet) -> dict:
    out: dict = {}
    for key, group in (("observation.state", "state"), ("action", "action")):
        if key in features:
            f = features[key]
            out[group] = {name: {**sl, "original_key": key} for name, sl in slices(f.names, f.shape[0], group).items()}
    visual = [f.key for f in features.user if f.is_visual]
    out["video"] = {k.rsplit(".", 1)[-1]: {"original_key": k} for k in visual}
    out["annotation"] = {"human.task_description": {"original_key": "task_index"}}
    return out


def entry_key(section: str, name: str, entry: dict) -> str:
    """The feature a modality entry reads (GR00T: `original_key`, else the section's default)."""
    if "original_key" in entry:
        return entry["original_key"]
    defaults = {"state": "observation.state", "action": "action", "video": f"observation.images.{name}",
                "annotation": f"annotation.{name}"}
    return defaults.get(section, f"{section}.{name}")


def renamed(kept: dict, rename: dict[str, str]) -> dict:
    """A kept modality.json after features are renamed (`edit rename-view`): `{old key: new key}`."""
    out = {}
    for section, entries in kept.items():
        out[section] = {}
        for name, entry in entries.items():
            key = entry_key(section, name, entry)
            out[section][name] = {**entry, "original_key": rename[key]} if key in rename else entry
    return out


def for_export(root: Path, features: FeatureSet) -> dict:
    """The kept `lola/modality.json` when the dataset has one, else the one derived from names."""
    path = root / layout.SIDECAR_DIR / KEPT_FILE
    if not path.exists():
        return modality(features)
    kept = json.loads(path.read_text())
    have = {f.key for f in features.all} | set(INDEX_COLUMNS)
    for section, entries in kept.items():
        for name, entry in entries.items():
            key = entry_key(section, name, entry)
            if key not in have:
                raise StoreError(f"{path}: {section}.{name} reads {key!r}, which the dataset does not have "
                                 "(renamed or dropped since it was written): fix the file, or delete it to export one "
                                 "derived from the features' names")
    return kept
