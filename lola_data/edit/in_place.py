"""Replace a dataset by a rebuilt one in a single directory exchange.

The new dataset is written into a scratch store `STORE/.edit-<name>/` (its own staging, so an
interrupted rebuild resumes where it stopped) and carries `lola/edit.json` with this edit's id.
One `renameat2` exchange swaps it with `STORE/<name>`; the old dataset is then deleted with the
scratch store. Re-running after a kill: before the exchange the scratch store is resumed (or
discarded if it belongs to another edit); after it, the id in the dataset shows the edit is
done and only the cleanup is left.
"""

from __future__ import annotations

import json
import shutil
import uuid
from collections.abc import Callable
from pathlib import Path

from lola_data.store.atomic import atomic_write_json, exchange_dirs, fsync_tree, recover_swap

EDIT_MARK = "lola/edit.json"


def _read(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def replace_dataset(root: Path, edit: dict, build: Callable[[Path, str], None]) -> bool:
    """Rebuild `root` with `build(scratch_store, name)`; False if this edit had already been swapped in."""
    store, name = root.parent, root.name
    scratch = store / f".edit-{name}"
    plan_path = scratch / "edit.json"
    pending = _read(plan_path)
    if pending is not None and pending["edit"] != edit:
        shutil.rmtree(scratch)  # an interrupted edit of another kind: the dataset is still the old one
        pending = None
    if pending is not None:
        mark = _read(root / EDIT_MARK)
        if mark is not None and mark.get("id") == pending["id"]:
            shutil.rmtree(scratch)  # the exchange happened; only the cleanup was left
            return False
    if pending is None:
        shutil.rmtree(scratch, ignore_errors=True)
        pending = {"id": uuid.uuid4().hex, "edit": edit}
        atomic_write_json(plan_path, pending)
    build(scratch, name)
    new = scratch / name
    atomic_write_json(new / EDIT_MARK, {"id": pending["id"], **edit})
    fsync_tree(new)
    recover_swap(new, root)
    exchange_dirs(new, root)
    shutil.rmtree(scratch)
    return True
