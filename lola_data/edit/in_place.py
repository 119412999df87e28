"""Replace a dataset by a rebuilt one in a single directory exchange.

The new dataset is written into a scratch store `STORE/.edit-<name>/` (its own staging, so an
interrupted rebuild resumes where it stopped) and carries `lola/edit.json` with this edit's id.
One `renameat2` exchange swaps it with `STORE/<name>`; the old dataset then goes with the
scratch store (renamed to `.edit-<name>.done-<id>` in one step, then deleted, its edit.json
last). Re-running after a kill: before the exchange the scratch store is resumed (or discarded
if it belongs to another edit); after it, the id in the dataset shows the edit is done and only
the cleanup is left. Once the cleanup has finished, running the command again applies the edit
again (indices refer to the current dataset).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import uuid
from collections.abc import Callable
from pathlib import Path

from lola_data.store.atomic import atomic_write_json, exchange_dirs, fsync_tree, recover_swap

EDIT_MARK = "lola/edit.json"
# Fault injection for the kill tests: SIGKILL this process at the named step ("built",
# "exchanged", "discarding").
KILL_AT_ENV = "LOLA_DATA_TEST_KILL_EDIT_AT"


def _step(name: str) -> None:
    if os.environ.get(KILL_AT_ENV) == name:
        os.kill(os.getpid(), signal.SIGKILL)


def _read(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def replace_dataset(root: Path, edit: dict, build: Callable[[Path, str], None]) -> bool:
    """Rebuild `root` with `build(scratch_store, name)`; False if this edit had already been swapped in."""
    store, name = root.parent, root.name
    scratch = store / f".edit-{name}"
    mark = _read(root / EDIT_MARK)
    finished = False
    for trash in store.glob(f".edit-{name}.done-*"):  # a swapped-in edit whose cleanup was cut short
        done = _read(trash / "edit.json")
        finished |= done is not None and done["edit"] == edit and mark is not None and mark.get("id") == done["id"]
        _remove(trash)
    if finished:
        return False
    plan_path = scratch / "edit.json"
    pending = _read(plan_path)
    if pending is not None and pending["edit"] != edit:
        shutil.rmtree(scratch)  # an interrupted edit of another kind: the dataset is still the old one
        pending = None
    if pending is not None:
        if mark is not None and mark.get("id") == pending["id"]:
            _discard(scratch, pending["id"])  # the exchange happened; only the cleanup was left
            return False
    if pending is None:
        shutil.rmtree(scratch, ignore_errors=True)
        pending = {"id": uuid.uuid4().hex, "edit": edit}
        atomic_write_json(plan_path, pending)
    build(scratch, name)
    new = scratch / name
    atomic_write_json(new / EDIT_MARK, {"id": pending["id"], **edit})
    fsync_tree(new)
    _step("built")
    recover_swap(new, root)
    exchange_dirs(new, root)
    _step("exchanged")
    _discard(scratch, pending["id"])
    return True


def _discard(scratch: Path, edit_id: str) -> None:
    """Rename first, then delete: a kill mid-delete must not leave a scratch store without its
    edit.json, which a re-run would take for a fresh start."""
    trash = scratch.with_name(f"{scratch.name}.done-{edit_id}")
    scratch.rename(trash)
    _step("discarding")
    _remove(trash)


def _remove(trash: Path) -> None:
    """Delete a finished scratch store, its edit.json last (what a re-run recognises it by)."""
    for child in trash.iterdir():
        if child.is_dir():
            shutil.rmtree(child)
        elif child.name != "edit.json":
            child.unlink()
    (trash / "edit.json").unlink(missing_ok=True)
    trash.rmdir()
