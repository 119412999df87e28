"""The five edit verbs; each returns a short summary dict for the CLI."""

from __future__ import annotations

import json
from pathlib import Path

from lola_data.edit.episode_copy import CopyPlan, Part, check_same_schema, copy_episodes, schema_of
from lola_data.edit.in_place import replace_dataset
from lola_data.errors import StoreError
from lola_data.store import DatasetReader
from lola_data.store.features import FeatureSet

IMAGES = "observation.images."


def _episodes(root: Path) -> int:
    return DatasetReader(root).num_episodes


def _check_indices(root: Path, episodes: list[int]) -> None:
    n = _episodes(root)
    bad = [e for e in episodes if not 0 <= e < n]
    if bad:
        raise StoreError(f"{root}: no episode {bad[0]} (it has {n}: 0..{n - 1})")


def _claim(target: Path, edit: dict) -> None:
    """A new dataset's name must be free, or hold an interrupted run of this very edit (resumed)."""
    if not target.exists():
        return
    source = target / "lola" / "source.json"
    edits = json.loads(source.read_text()).get("edits", []) if source.exists() else []
    if not edits or edits[-1] != edit:
        raise StoreError(f"{target}: already exists")


def _rebuild(root: Path, edit: dict, plan: CopyPlan) -> dict:
    schema = schema_of(root, plan, edit)
    done = replace_dataset(root, edit, lambda scratch, name: copy_episodes(plan, scratch, name, schema))
    r = DatasetReader(root)
    return {"dataset": str(root), "episodes": r.num_episodes, "frames": r.num_frames, "applied": done}


def delete_episodes(root: Path, episodes: list[int]) -> dict:
    _check_indices(root, episodes)
    gone = set(episodes)
    keep = [e for e in range(_episodes(root)) if e not in gone]
    if not keep:
        raise StoreError(f"{root}: deleting every episode would leave an empty dataset (remove the folder instead)")
    plan = CopyPlan([Part(root, keep)], keep_tasks=True)
    return _rebuild(root, {"op": "delete-episodes", "episodes": sorted(gone)}, plan)


def recompute_stats(root: Path) -> dict:
    plan = CopyPlan([Part(root, list(range(_episodes(root))))], keep_tasks=True)
    return _rebuild(root, {"op": "recompute-stats"}, plan)


def rename_view(root: Path, old: str, new: str) -> dict:
    features: FeatureSet = DatasetReader(root).features
    old_key, new_key = (v if v.startswith(IMAGES) else IMAGES + v for v in (old, new))
    if old_key not in features or not features[old_key].is_visual:
        cameras = ", ".join(features.video_keys + features.image_keys)
        raise StoreError(f"{root}: no camera {old_key!r} (it has {cameras})")
    if new_key in features:
        raise StoreError(f"{root}: {new_key!r} already exists")
    plan = CopyPlan([Part(root, list(range(_episodes(root))))], rename={old_key: new_key}, keep_tasks=True)
    return _rebuild(root, {"op": "rename-view", "from": old_key, "to": new_key}, plan)


def split(root: Path, *, fraction: float | None = None, episodes: list[int] | None = None,
          names: tuple[str, str] | None = None) -> dict:
    """Two new datasets beside `root`: the first gets the first `fraction` of the episodes (or the
    listed ones), the second the rest; `root` itself is left as it was."""
    n = _episodes(root)
    if (fraction is None) == (episodes is None):
        raise StoreError("split takes one of --fraction or --episodes")
    if episodes is None:
        if not 0 < fraction < 1:
            raise StoreError(f"split --fraction {fraction}: must be between 0 and 1")
        first = list(range(round(n * fraction)))
    else:
        _check_indices(root, episodes)
        first = sorted(set(episodes))
    chosen = set(first)
    second = [e for e in range(n) if e not in chosen]
    if not first or not second:
        raise StoreError(f"{root}: that split leaves one part empty ({len(first)} and {len(second)} of {n} episodes)")
    names = names or (f"{root.name}_a", f"{root.name}_b")
    if names[0] == names[1] or root.name in names:  # one name twice would append the second part to the first
        raise StoreError(f"split --names: two new names, different from each other and from {root.name!r}; "
                         f"got {','.join(names)}")
    jobs = [(name, CopyPlan([Part(root, part)]), {"op": "split", "from": root.name, "episodes": part})
            for name, part in zip(names, (first, second))]
    for name, _plan, edit in jobs:
        _claim(root.parent / name, edit)
    out = {}
    for name, plan, edit in jobs:
        copy_episodes(plan, root.parent, name, schema_of(root, plan, edit))
        out[name] = len(plan.parts[0].episodes)
    return {"dataset": str(root), "parts": out}


def merge(roots: list[Path], into: str) -> dict:
    """One new dataset `into` (in the first dataset's store) holding every episode of `roots`, in
    order; task and episode indices are renumbered. The inputs are left as they were."""
    check_same_schema(roots)
    store = roots[0].parent
    target = store / into
    edit = {"op": "merge", "from": [r.name for r in roots]}
    _claim(target, edit)
    parts = [Part(r, list(range(_episodes(r))), key_prefix=f"{i:03d}-{r.name}/") for i, r in enumerate(roots)]
    plan = CopyPlan(parts)
    copy_episodes(plan, store, into, schema_of(roots[0], plan, edit))
    r = DatasetReader(target)
    return {"dataset": str(target), "episodes": r.num_episodes, "frames": r.num_frames, "tasks": len(r.tasks)}
