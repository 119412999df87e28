"""Several processes write one dataset at once: every episode lands once, and episode indices
follow the order docs/store.md states: seal order across seals, key order within each seal (so
writers that only stage, followed by one seal, give key order over the whole dataset)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers import small_episode
from kill_target import SCHEMA, length_of
from lola_data.store import DatasetReader, DatasetWriter, validate_dataset
from lola_data.store import layout
from lola_data.store.seal import read_ledger
from lola_data.store.writer import episode_key

HERE = Path(__file__).parent
# kill_target's schema has tiny size caps: a writer that seals as it goes seals many times
WORKER = """
import sys
from kill_target import SCHEMA, length_of
from helpers import small_episode
from lola_data.store import DatasetWriter, episode_key
store, part, parts, n, mode = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
w = DatasetWriter(store, "ds", SCHEMA, auto_seal=mode == "seal")
for i in range(part, n, parts):
    cols, tasks = small_episode(SCHEMA.features, 0, i, length_of(i))
    w.add_episode(episode_key(i), cols, tasks)
w.close(seal_staged=mode == "seal")
"""


def _run_writers(store: Path, n: int, parts: int, mode: str) -> None:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), str(HERE.parent)]))
    procs = [subprocess.Popen([sys.executable, "-c", WORKER, str(store), str(p), str(parts), str(n), mode], env=env,
                              stderr=subprocess.PIPE) for p in range(parts)]
    for p in procs:
        assert p.wait(timeout=180) == 0, p.stderr.read().decode()


def _keys_in_index_order(root: Path) -> list[str]:
    ledger = read_ledger(root)
    assert sorted(ledger) == list(range(len(ledger)))  # episode indices 0..E-1, no gaps
    return [ledger[e] for e in range(len(ledger))]


def _seals(root: Path) -> list[tuple[int, int]]:
    """(first episode, episodes) of each seal, from the dataset's seal log."""
    lines = (root / layout.SEALS_PATH).read_text().splitlines()
    return [(d["first_episode"], d["episodes"]) for d in map(json.loads, lines)]


def _check_content(root: Path, keys: list[str]) -> None:
    r = DatasetReader(root)
    for e, key in enumerate(keys):
        i = int(key)
        np.testing.assert_array_equal(r.frames(e)["observation.state"],
                                      small_episode(SCHEMA.features, 0, i, length_of(i))[0]["observation.state"])


@pytest.mark.parametrize("mode", ["seal", "stage"])
def test_three_processes_share_one_dataset_in_the_documented_order(tmp_path, mode):
    """mode seal: each writer seals at its size caps and when it closes; mode stage: the writers
    only stage, then one seal commits everything."""
    n, parts = 12, 3
    _run_writers(tmp_path, n, parts, mode)
    root = tmp_path / "ds"
    if mode == "stage":
        assert not (root / layout.INFO_PATH).exists()  # nothing committed yet
        DatasetWriter(tmp_path, "ds", SCHEMA).close()  # the one seal
    validate_dataset(root)
    keys = _keys_in_index_order(root)
    assert sorted(keys) == [episode_key(i) for i in range(n)]  # each exactly once
    seals = _seals(root)
    assert [first for first, _ in seals] == list(np.cumsum([0] + [k for _, k in seals])[:-1])  # seals append
    assert sum(k for _, k in seals) == n
    for first, count in seals:  # key order within each seal
        assert keys[first:first + count] == sorted(keys[first:first + count]), (first, count, keys)
    if mode == "stage":
        assert len(seals) == 1 and keys == [episode_key(i) for i in range(n)]  # key order over the whole dataset
    _check_content(root, keys)


def test_a_later_seal_appends_after_earlier_ones_whatever_the_keys(tmp_path):
    """Sealed episodes are never renumbered: keys sealed later come later, even when they sort first."""
    def write(keys: range) -> None:
        with DatasetWriter(tmp_path, "ds", SCHEMA, auto_seal=False) as w:
            for i in keys:
                cols, tasks = small_episode(SCHEMA.features, 0, i, length_of(i))
                w.add_episode(episode_key(i), cols, tasks)

    write(range(3, 6))
    write(range(0, 3))
    root = tmp_path / "ds"
    keys = _keys_in_index_order(root)
    assert keys == [episode_key(i) for i in (3, 4, 5, 0, 1, 2)]
    assert _seals(root) == [(0, 3), (3, 3)]
    _check_content(root, keys)
