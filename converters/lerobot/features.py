"""Source features -> the store's canonical features, as data a user can read in the report.

- cameras (`image` / `video`): `observation.images.<view>`, the view from views.yaml or the
  `--views` YAML (a null there drops the camera, on the record); CHW shapes become HWC;
- `observation.state` / `state` -> `observation.state`, `action` / `actions` -> `action`, as
  float32; any other numeric or string feature keeps its key;
- GR00T's task columns (integer `annotation.*` features, such as
  `annotation.human.action.task_description`) keep their key; their values are task indices, kept
  valid when the tasks are renumbered (`episode.load_episode`);
- `names` flattened to one string per dimension: `{"motors": [...]}`, `[[...]]` and plain
  lists are kept; null or a list of the wrong length (LIBERO's `["state"]`) get generated
  names `<feature>_<i>`, listed in the report.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from converters.lerobot.source import INDEX_KEYS, LeRobotSource, SourceError

VIEWS_TABLE = Path(__file__).with_name("views.yaml")
IMAGE_PREFIX = "observation.images."
STATE_KEYS = ("observation.state", "state")
ACTION_KEYS = ("action", "actions")
VISUAL = ("image", "video")
TASK_COLUMN_PREFIX = "annotation."  # GR00T: per-frame indices into the tasks table


def _default_views() -> dict[str, str]:
    table = yaml.safe_load(VIEWS_TABLE.read_text())
    return {name.lower(): view for view, names in table.items() for name in names}


def load_view_overrides(path: Path | None) -> dict[str, str | None]:
    """`{source camera key or its short name: view name, or null to drop it}`."""
    if path is None:
        return {}
    try:
        data = yaml.safe_load(Path(path).read_text())
    except FileNotFoundError:
        raise SourceError(f"{path}: no such views file") from None
    except yaml.YAMLError as exc:
        raise SourceError(f"{path}: not valid YAML ({exc})") from None
    data = data.get("views", data) if isinstance(data, dict) else data
    if not isinstance(data, dict):
        raise SourceError(f"{path}: expected a mapping of camera key -> view name")
    for k, v in data.items():
        if v is not None and (not isinstance(v, str) or not re.fullmatch(r"[A-Za-z0-9_]+", v)):
            raise SourceError(f"{path}: {k}: view name {v!r} must be letters, digits and '_' (or null to drop)")
    return {str(k): v for k, v in data.items()}


def short_name(key: str) -> str:
    return key[len(IMAGE_PREFIX):] if key.startswith(IMAGE_PREFIX) else key


def view_for(key: str, overrides: dict[str, str | None], table: dict[str, str]) -> tuple[str | None, str]:
    """(view or None to drop, where the choice came from)."""
    short = short_name(key)
    for k in (key, short):
        if k in overrides:
            return overrides[k], "override"
    if short.lower() in table:
        return table[short.lower()], "default table"
    return re.sub(r"[^A-Za-z0-9_]+", "_", short).strip("_").lower() or "camera", "kept (not in the table)"


def normalize_names(names, dim: int) -> list[str] | None:
    """One string per dimension, or None when the source names cannot give that."""
    if isinstance(names, dict):
        values = [v for v in names.values() if isinstance(v, list)]
        names = [x for v in values for x in v] if values else None
    if isinstance(names, list) and len(names) == 1 and isinstance(names[0], list):
        names = names[0]
    if isinstance(names, list) and len(names) == dim and all(isinstance(n, (str, int)) for n in names):
        return [str(n) for n in names]
    return None


def hwc_shape(spec: dict) -> list[int]:
    shape = [int(s) for s in spec.get("shape", [])]
    names = spec.get("names") or []
    channels_first = (isinstance(names, list) and names and str(names[0]).startswith("channel")) or (
        len(shape) == 3 and shape[0] in (1, 3) and shape[2] not in (1, 3))
    return [shape[1], shape[2], shape[0]] if len(shape) == 3 and channels_first else shape


def _numeric(dtype) -> bool:
    if not isinstance(dtype, str):
        return False
    try:
        return np.dtype(dtype).kind in "biuf"
    except TypeError:
        return False


@dataclass
class FeaturePlan:
    """How each source feature lands in the store."""

    features: dict[str, dict] = field(default_factory=dict)  # canonical key -> feature spec
    source_of: dict[str, str] = field(default_factory=dict)  # canonical key -> source key
    views: dict[str, dict] = field(default_factory=dict)  # source camera key -> {view, why}
    dropped: dict[str, str] = field(default_factory=dict)  # source key -> reason
    generated_names: dict[str, str] = field(default_factory=dict)  # source key -> the names given
    converted: dict[str, str] = field(default_factory=dict)  # source key -> dtype change
    task_columns: list[str] = field(default_factory=list)  # canonical keys whose values are task indices

    @property
    def cameras(self) -> dict[str, str]:
        """canonical camera key -> source key."""
        return {k: s for k, s in self.source_of.items() if self.features[k]["dtype"] in VISUAL}


def plan_features(src: LeRobotSource, overrides: dict[str, str | None],
                  unrecorded: dict[str, str] | None = None) -> FeaturePlan:
    """`unrecorded`: cameras declared without any file (`source.check_paths`), dropped with that reason."""
    table = _default_views()
    plan = FeaturePlan()

    def claim(canonical: str, key: str) -> None:
        if canonical in plan.source_of:
            raise SourceError(f"{src.root / 'meta/info.json'}: {plan.source_of[canonical]!r} and {key!r} both map to "
                              f"{canonical!r}; give one another view with --views")
        plan.source_of[canonical] = key

    for key, spec in src.features.items():
        if key in INDEX_KEYS:
            continue
        dtype = spec.get("dtype")
        if dtype in VISUAL and key in (unrecorded or {}):
            plan.dropped[key] = unrecorded[key]
            continue
        if dtype in VISUAL:
            view, why = view_for(key, overrides, table)
            plan.views[key] = {"view": view, "why": why}
            if view is None:
                plan.dropped[key] = "camera dropped by the --views file"
                continue
            shape = hwc_shape(spec)
            if len(shape) != 3 or shape[2] != 3:
                plan.dropped[key] = f"camera of shape {spec.get('shape')} is not RGB (the store keeps HWC RGB)"
                continue
            canonical = IMAGE_PREFIX + view
            claim(canonical, key)
            plan.features[canonical] = {"dtype": dtype, "shape": shape}
            continue
        shape = [int(s) for s in spec.get("shape", [])]
        if dtype != "string" and not _numeric(dtype):
            plan.dropped[key] = f"dtype {dtype!r}: the store keeps numbers, strings and cameras"
            continue
        if dtype != "string" and len(shape) != 1:
            plan.dropped[key] = f"shape {shape}: the store keeps scalars and vectors only"
            continue
        canonical = "observation.state" if key in STATE_KEYS else "action" if key in ACTION_KEYS else key
        if "/" in canonical:
            canonical = canonical.replace("/", ".")
        claim(canonical, key)
        if dtype == "string":
            plan.features[canonical] = {"dtype": "string", "shape": [1], "names": None}
            continue
        out_dtype = "float32" if canonical in ("observation.state", "action") else dtype
        if canonical.startswith(TASK_COLUMN_PREFIX) and np.dtype(dtype).kind in "iu" and shape == [1]:
            plan.task_columns.append(canonical)
        if out_dtype != dtype:
            plan.converted[key] = f"{dtype} stored as {out_dtype} (the store's state and action dtype)"
        names = normalize_names(spec.get("names"), shape[0])
        if names is None and shape != [1]:
            stem = canonical.split(".")[-1]
            names = [f"{stem}_{i}" for i in range(shape[0])]
            plan.generated_names[key] = f"{stem}_0..{stem}_{shape[0] - 1}"
        plan.features[canonical] = {"dtype": out_dtype, "shape": shape, "names": names}
    if not plan.cameras and "observation.state" not in plan.features:
        raise SourceError(f"{src.root / 'meta/info.json'}: no camera and no state feature to convert")
    return plan
