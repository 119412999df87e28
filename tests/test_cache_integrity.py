"""Freshness by content and checksums of the cache's own bytes, on real files with real damage:
a copy is served, a same-size edit and 16 inverted bytes are refused, a repair touches only the
damaged episode."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import crc32c
import numpy as np
import pytest
import yaml

from cache_damage import invert, invert_history_row, invert_jpeg_frame, swap_two_action_rows
from lola_data.cache import SampleCache, build_store_cache
from lola_data.cache.check import cache_state
from lola_data.cli import main
from lola_data.errors import StoreError
from stream_helpers import write_indexed

PRETRAIN = str(Path(__file__).resolve().parents[1] / "mixtures" / "pretrain.yaml")
NAME = "fractal20220817_data"  # a dataset of the pretraining spec, so `mix --allow-missing` samples it
LENGTHS = [12, 10, 8]


@pytest.fixture()
def store(tmp_path):
    write_indexed(tmp_path / "store", NAME, LENGTHS, ("primary",))
    build_store_cache(tmp_path / "store", progress=False)
    return tmp_path / "store"


def _cache(store: Path) -> Path:
    return store / NAME / "lola" / "cache"


def _mix(store: Path) -> int:
    """Every frame of the dataset is a sample's current view and in a history (30 frames, 90 samples)."""
    return main(["mix", "--spec", PRETRAIN, "--store", str(store), "--allow-missing", "--workers", "0",
                 "--batch-size", "30", "--samples", "90"])


def _last_error(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err.strip().splitlines()[-1]


def _row(episode: int, frame: int) -> int:
    return sum(LENGTHS[:episode]) + frame


def _invert_history_row(store: Path, row: int) -> Path:
    return invert_history_row(_cache(store), row)


def _invert_jpeg_frame(store: Path, row: int) -> Path:
    return invert_jpeg_frame(_cache(store), row)


def _swap_two_action_rows(store: Path) -> Path:
    return swap_two_action_rows(sorted((store / NAME / "data").glob("*/*.parquet"))[0])


def test_a_plain_copy_of_a_store_is_served_without_a_rebuild(store, tmp_path, capsys):
    copy = tmp_path / "copy"
    subprocess.run(["cp", "-r", str(store), str(copy)], check=True)
    data = sorted((copy / NAME / "data").glob("*/*.parquet"))[0]
    original = store / data.relative_to(copy)
    assert data.stat().st_mtime_ns != original.stat().st_mtime_ns  # a real copy: new times, same bytes
    manifest = _cache(copy) / "manifest.json"
    built = (manifest.stat().st_ino, manifest.read_bytes())

    assert _mix(copy) == 0
    assert main(["cache", "build", str(copy)]) == 0
    assert (manifest.stat().st_ino, manifest.read_bytes()) == built  # the cache folder was never replaced
    # The content check is remembered under the copy's own times, so the next open only stats.
    seen = json.loads((_cache(copy) / "verified.json").read_text())["seen"]
    st = data.stat()
    assert seen[data.relative_to(copy / NAME).as_posix()] == [st.st_size, st.st_mtime_ns, st.st_ctime_ns]
    assert main(["validate", str(copy), "--deep"]) == 0
    assert "cache fresh" in capsys.readouterr().out


def test_a_same_size_edit_with_its_mtime_put_back_is_refused_by_the_stream_and_validate_deep(store, capsys):
    path = _swap_two_action_rows(store)
    rel = path.relative_to(store / NAME).as_posix()
    assert _mix(store) == 1
    line = _last_error(capsys)
    assert f"{rel} changed (same size, other content)" in line and "lola-data cache build" in line
    assert main(["validate", str(store), "--deep"]) == 1
    line = _last_error(capsys)
    assert f"stale sampling cache: {rel} changed (same size, other content)" in line


def test_validate_deep_reads_every_source_even_where_size_and_times_vouch_for_it(store, capsys):
    path = _swap_two_action_rows(store)
    # A memo vouching for the edited file's new times (as one written on a file system whose
    # ctime does not move would): the cheap look trusts it, the deep one reads the bytes.
    memo, st = _cache(store) / "verified.json", path.stat()
    key = crc32c.crc32c((_cache(store) / "manifest.json").read_bytes())
    memo.write_text(json.dumps({"manifest_crc32c": key,
                                "seen": {path.relative_to(store / NAME).as_posix(): [st.st_size, st.st_mtime_ns, st.st_ctime_ns]}}))
    assert cache_state(store / NAME)[0] == "fresh"
    assert cache_state(store / NAME, deep=True)[0] == "stale"
    assert main(["validate", str(store), "--deep"]) == 1
    assert "changed (same size, other content)" in _last_error(capsys)


@pytest.mark.parametrize("damage, name", [(_invert_history_row, "primary.112.u8.npy"),
                                          (_invert_jpeg_frame, "primary.224.jpg")],
                         ids=["raw history array", "jpeg that still decodes"])
def test_16_inverted_bytes_in_the_cache_are_reported_by_validate_deep_and_refused_by_the_stream(store, capsys,
                                                                                                damage, name):
    row = _row(1, 7)
    damage(store, row)
    assert main(["validate", str(store), "--deep"]) == 1
    line = _last_error(capsys)
    assert f"{name}: frame row {row} (episode 1) fails its CRC-32C check" in line
    assert f"run `lola-data cache build {store} --datasets {NAME} --verify`" in line

    cache = SampleCache(store / NAME)
    size = 112 if name.endswith(".npy") else 224
    cache.frames("primary", size, np.array([row - 1]), np.empty((1, 3, size, size), np.uint8))  # its neighbour is fine
    with pytest.raises(StoreError, match=f"{name}: frame row {row} is damaged \\(episode 1, frame 7; fails its CRC"):
        cache.frames("primary", size, np.array([row]), np.empty((1, 3, size, size), np.uint8))
    assert _mix(store) == 1
    line = _last_error(capsys)
    assert line.startswith("lola-data: error: ") and f"{name}: frame row {row} is damaged" in line and "--verify`" in line


def test_inverted_bytes_in_an_episodes_numeric_rows_are_refused_by_the_stream(store, capsys):
    path = _cache(store) / "action.npy"
    arr = np.load(path, mmap_mode="r")
    invert(path, arr.offset + _row(2, 3) * arr.shape[1] * 4, 4)  # one float of episode 2's actions
    del arr
    assert _mix(store) == 1
    assert "action.npy: the row range of episode 2 is damaged" in _last_error(capsys)
    assert main(["validate", str(store), "--deep"]) == 1
    assert "action.npy: episode 2 fails its CRC-32C check" in _last_error(capsys)


def test_cache_build_verify_repairs_only_the_damaged_episode(store, capsys):
    cache = _cache(store)
    pristine = {p.name: p.read_bytes() for p in cache.iterdir() if p.name != "verified.json"}
    inodes = {p.name: p.stat().st_ino for p in cache.iterdir()}
    _invert_history_row(store, _row(1, 2))
    _invert_jpeg_frame(store, _row(1, 9))
    state = np.load(cache / "state.npy", mmap_mode="r")
    invert(cache / "state.npy", state.offset + _row(1, 0) * state.shape[1] * 4, 8)
    del state

    assert main(["cache", "build", str(store)]) == 0  # without --verify: sizes and headers, no full read
    assert (cache / "primary.112.u8.npy").read_bytes() != pristine["primary.112.u8.npy"]
    capsys.readouterr()
    assert main(["cache", "build", str(store), "--verify"]) == 0
    assert f"ok  {NAME}: repaired episode 1 in place" in capsys.readouterr().out
    assert {p.name: p.read_bytes() for p in cache.iterdir() if p.name != "verified.json"} == pristine
    assert {p.name: p.stat().st_ino for p in cache.iterdir()} == inodes  # written in place, nothing rebuilt
    assert main(["validate", str(store), "--deep"]) == 0


def test_damage_outside_the_checksummed_pieces_rebuilds_the_whole_cache(store, capsys):
    cache = _cache(store)
    invert(cache / "primary.112.u8.npy", 20, 2)  # inside the .npy header
    with pytest.raises(StoreError, match="primary.112.u8.npy: its .npy header is damaged"):
        SampleCache(store / NAME)
    capsys.readouterr()
    assert main(["cache", "build", str(store), "--verify"]) == 0
    assert "primary.112.u8.npy: its .npy header fails its CRC-32C check; rebuilding the whole cache" in \
        capsys.readouterr().err
    assert main(["validate", str(store), "--deep"]) == 0


def test_frame_filters_refuse_damaged_numeric_rows_before_judging_frames(store, tmp_path, capsys):
    spec = tmp_path / "filtered.yaml"
    spec.write_text(yaml.safe_dump({
        "name": "filtered", "seed": 1, "batch_size": 6,
        "sample": {"views": ["primary"], "history": {"frames": 2, "spacing": {"frames": 1}}, "action_horizon": 4,
                   "state_width": 4, "action_width": 4},
        "datasets": [{"name": NAME, "weight": 1, "filters": [{"type": "noop", "threshold": 1e-4}]}]}))
    argv = ["mix", "--spec", str(spec), "--store", str(store), "--samples", "12", "--index-only"]
    assert main(argv) == 0
    state = np.load(_cache(store) / "state.npy", mmap_mode="r")
    invert(_cache(store) / "state.npy", state.offset + _row(2, 1) * state.shape[1] * 4, 4)
    del state
    assert main(argv) == 1  # --index-only: no sample is assembled, only the filters read the rows
    assert "state.npy: the row range of episode 2 is damaged" in _last_error(capsys)
