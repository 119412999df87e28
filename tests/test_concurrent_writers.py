"""Several processes write one dataset at once: every episode lands once, ordered by key."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from helpers import small_episode
from kill_target import SCHEMA, length_of
from lola_data.store import DatasetReader, validate_dataset
from lola_data.store.seal import read_ledger
from lola_data.store.writer import episode_key

HERE = Path(__file__).parent
WORKER = """
import sys
from kill_target import SCHEMA, length_of
from helpers import small_episode
from lola_data.store import DatasetWriter, episode_key
store, part, parts, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
with DatasetWriter(store, "ds", SCHEMA) as w:
    for i in range(part, n, parts):
        cols, tasks = small_episode(SCHEMA.features, 0, i, length_of(i))
        w.add_episode(episode_key(i), cols, tasks)
"""


def test_three_processes_share_one_dataset(tmp_path):
    n, parts = 12, 3
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), str(HERE.parent)]))
    procs = [subprocess.Popen([sys.executable, "-c", WORKER, str(tmp_path), str(p), str(parts), str(n)], env=env,
                              stderr=subprocess.PIPE) for p in range(parts)]
    for p in procs:
        assert p.wait(timeout=180) == 0, p.stderr.read().decode()
    root = tmp_path / "ds"
    validate_dataset(root)
    ledger = read_ledger(root)
    keys = [ledger[e] for e in sorted(ledger)]
    assert sorted(keys) == [episode_key(i) for i in range(n)]  # each exactly once
    r = DatasetReader(root)
    for e, key in enumerate(keys):
        i = int(key)
        np.testing.assert_array_equal(r.frames(e)["observation.state"],
                                      small_episode(SCHEMA.features, 0, i, length_of(i))[0]["observation.state"])
