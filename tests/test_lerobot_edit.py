"""`lola-data edit`: each verb gives a valid dataset holding exactly the expected episodes (video
packets carried over, stats re-derived, sidecar consistent, cache gone), and a SIGKILL at any
moment of an in-place edit leaves the old dataset or the new one."""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import FPS, small_episode, small_features, write_dataset
from lola_data import edit
from lola_data.cli import main
from lola_data.edit.in_place import KILL_AT_ENV
from lola_data.errors import LolaDataError
from lola_data.store import DatasetReader, DatasetSchema, VideoEncoding, validate_dataset
from lola_data.store import stats as st
from lola_data.store.seal import read_ledger

LENGTHS = [6, 9, 4, 8, 7]
SCHEMA = DatasetSchema(fps=FPS, features=small_features(), robot_type="test_arm")
CAM = "observation.images.primary"


def _dataset(store: Path, name: str = "ds", seed: int = 0, lengths=LENGTHS) -> Path:
    write_dataset(store, name, SCHEMA, lengths, seed=seed)
    (store / name / "lola" / "cache").mkdir()  # a sampling cache of the old episodes
    (store / name / "lola" / "notes_episodes.jsonl").write_text(
        "".join(json.dumps({"key": k, "note": f"source episode {e}"}) + "\n" for e, k in read_ledger(store / name).items()))
    return store / name


def _same_episode(new: DatasetReader, e: int, old: DatasetReader, f: int) -> None:
    a, b = new.frames(e), old.frames(f)
    for key in ("observation.state", "action", "observation.reward", "observation.images.wrist", "frame_index"):
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert [new.tasks[t] for t in a["task_index"]] == [old.tasks[t] for t in b["task_index"]]
    n = len(a["index"])
    cam = new.features.video_keys[0]  # packet copy: the same bitstream, the same decoded frames
    np.testing.assert_array_equal(new.video_frames(e, cam, np.arange(n)), old.video_frames(f, CAM, np.arange(n)))


def _expect_stats(r: DatasetReader) -> None:
    """stats.json is derived from this dataset's frames alone."""
    state = np.concatenate([r.frames(e)["observation.state"] for e in range(r.num_episodes)])
    got = json.loads((r.root / "meta/stats.json").read_text())["observation.state"]
    want = st.vector_stats(state)
    for k in ("min", "max", "mean", "std"):
        np.testing.assert_allclose(got[k], want[k], rtol=1e-9, atol=1e-12)
    assert got["count"] == [len(state)]


def test_delete_episodes_keeps_the_rest_task_indices_and_sidecar(tmp_path):
    root = _dataset(tmp_path / "store")
    shutil.copytree(root, tmp_path / "old")
    old = DatasetReader(tmp_path / "old")
    keys = read_ledger(root)
    edit.delete_episodes(root, [1, 3])
    validate_dataset(root)
    new = DatasetReader(root)
    assert new.num_episodes == 3 and new.tasks == old.tasks
    for e, f in enumerate([0, 2, 4]):
        _same_episode(new, e, old, f)
    assert list(read_ledger(root).values()) == [keys[0], keys[2], keys[4]]
    notes = [json.loads(x)["note"] for x in (root / "lola/notes_episodes.jsonl").read_text().splitlines()]
    assert notes == ["source episode 0", "source episode 2", "source episode 4"]
    assert not (root / "lola/cache").exists()
    source = json.loads((root / "lola/source.json").read_text())
    assert source["edits"] == [{"op": "delete-episodes", "episodes": [1, 3]}]
    _expect_stats(new)
    with pytest.raises(LolaDataError, match="no episode 7"):
        edit.delete_episodes(root, [7])


def test_rename_view_and_recompute_stats(tmp_path):
    root = _dataset(tmp_path / "store")
    shutil.copytree(root, tmp_path / "old")
    old = DatasetReader(tmp_path / "old")
    edit.rename_view(root, "primary", "top")
    new = DatasetReader(root)
    assert new.features.video_keys == ["observation.images.top"] and "observation.images.primary" not in new.features
    for e in range(len(LENGTHS)):
        _same_episode(new, e, old, e)
    stats = json.loads((root / "meta/stats.json").read_text())
    stats["observation.state"]["mean"] = [0.0, 0.0, 0.0]  # stale stats
    (root / "meta/stats.json").unlink()
    (root / "meta/stats.json").write_text(json.dumps(stats))
    edit.recompute_stats(root)
    validate_dataset(root)
    _expect_stats(DatasetReader(root))
    with pytest.raises(LolaDataError, match="no camera 'observation.images.primary'"):
        edit.rename_view(root, "primary", "front")


def test_split_and_merge_renumber_tasks_and_indices(tmp_path):
    store = tmp_path / "store"
    root = _dataset(store)
    old = DatasetReader(root)
    edit.split(root, fraction=0.6, names=("train", "val"))
    a, b = DatasetReader(store / "train"), DatasetReader(store / "val")
    assert (a.num_episodes, b.num_episodes) == (3, 2)
    for e in range(3):
        _same_episode(a, e, old, e)
    for e in range(2):
        _same_episode(b, e, old, 3 + e)
    assert set(b.tasks) <= set(old.tasks) and len(b.tasks) == len(set().union(*(b.episode(e).tasks for e in range(2))))
    other = _dataset(store, "other", seed=5, lengths=[5, 3])
    edit.merge([store / "val", other], "merged")
    m = DatasetReader(store / "merged")
    validate_dataset(store / "merged")
    assert m.num_episodes == 4 and m.num_frames == 7 + 8 + 5 + 3
    assert m.frames(3)["index"][-1] == m.num_frames - 1  # global index renumbered, contiguous
    _same_episode(m, 0, b, 0)
    _same_episode(m, 2, DatasetReader(other), 0)
    assert m.tasks == list(dict.fromkeys(t for e in range(4) for t in m.episode(e).tasks))
    _expect_stats(m)
    with pytest.raises(LolaDataError, match="already exists"):
        edit.merge([store / "val", other], "train")


def test_merge_refuses_a_different_schema(tmp_path):
    store = tmp_path / "store"
    _dataset(store)
    write_dataset(store, "odd", DatasetSchema(fps=FPS + 5, features=small_features(), robot_type="x"), [4])
    with pytest.raises(LolaDataError, match="fps 15"):
        edit.merge([store / "ds", store / "odd"], "m")
    h264 = DatasetSchema(fps=FPS, features=small_features(), robot_type="x", video=VideoEncoding(vcodec="libx264"))
    write_dataset(store, "h264", h264, [4])
    with pytest.raises(LolaDataError, match="re-encode one first"):
        edit.merge([store / "ds", store / "h264"], "m")


def _edit_proc(root: Path, kill_at: str | None = None) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k != KILL_AT_ENV}
    if kill_at:
        env[KILL_AT_ENV] = kill_at
    return subprocess.Popen([sys.executable, "-m", "lola_data.cli", "edit", str(root), "delete-episodes", "0,2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)


def _expect_edited(root: Path) -> None:
    r = DatasetReader(root)
    assert r.num_episodes == 3
    want = [small_episode(SCHEMA.features, 0, i, LENGTHS[i])[0]["observation.state"] for i in (1, 3, 4)]
    for e in range(3):
        np.testing.assert_array_equal(r.frames(e)["observation.state"], want[e])


@pytest.mark.parametrize("step, visible", [("built", 5), ("exchanged", 3), ("discarding", 3)])
def test_a_kill_at_each_step_of_the_swap_then_rerun_applies_the_edit_once(tmp_path, step, visible):
    store = tmp_path / "store"
    root = _dataset(store)
    assert _edit_proc(root, kill_at=step).wait(timeout=120) == -signal.SIGKILL
    validate_dataset(root)
    assert DatasetReader(root).num_episodes == visible
    p = _edit_proc(root)  # the same command again: finishes the edit, never applies it twice
    assert p.wait(timeout=120) == 0, p.stderr.read().decode()
    assert (b"applied=False" in p.stdout.read()) == (step != "built")
    _expect_edited(root)
    assert not list(store.glob(".edit-ds*"))
    assert not (store / ".edit-ds").exists()


def test_sigkill_during_an_in_place_edit_leaves_old_or_new(tmp_path):
    ref = _dataset(tmp_path / "ref")
    t0 = time.perf_counter()
    assert _edit_proc(ref).wait(timeout=120) == 0
    duration = time.perf_counter() - t0
    rng = random.Random(7)
    seen = set()
    for trial in range(3):
        store = tmp_path / f"t{trial}"
        root = _dataset(store)
        proc = _edit_proc(root)
        time.sleep(rng.uniform(0.3, duration))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        validate_dataset(root)
        n = DatasetReader(root).num_episodes
        assert n in (5, 3), n
        seen.add(n)
        if n == 5 or (store / ".edit-ds").exists():  # not finished: the same command finishes it
            assert _edit_proc(root).wait(timeout=120) == 0
        assert not (store / ".edit-ds").exists(), trial
        _expect_edited(root)
    assert 5 in seen, seen  # some kills landed before the exchange


def test_edit_cli_errors_are_one_line(tmp_path, capsys):
    root = _dataset(tmp_path / "store", lengths=[4, 5])
    for args, code, words in [(["delete-episodes", "0,9"], 1, "no episode 9 (it has 2: 0..1)"),
                              (["delete-episodes", "0,x"], 2, "must be comma-separated integers, got '0,x'"),
                              (["split", "--fraction", "0.2"], 1, "leaves one part empty"),
                              (["split", "--fraction", "0.5", "--names", "x,x"], 1, "two new names"),
                              (["rename-view", "nope", "top"], 1, "no camera 'observation.images.nope'")]:
        assert main(["edit", str(root), *args]) == code
        err = capsys.readouterr().err
        assert words in err and err.count("\n") == 1, (args, err)
    validate_dataset(root)
    assert DatasetReader(root).num_episodes == 2
    assert sorted(p.name for p in root.parent.iterdir() if not p.name.startswith(".")) == ["ds"]  # no part written
