"""SIGKILL a converting process at random instants: the store stays valid, no partial episode is
ever visible, and re-running the same command ends with exactly the expected episodes."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from helpers import small_episode
from kill_target import SCHEMA, length_of
from lola_data.store import DatasetReader, validate_dataset
from lola_data.store.seal import read_ledger
from lola_data.store.writer import episode_key

N_EPISODES = 10
TRIALS = 20
HERE = Path(__file__).parent


def _run(store: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), str(HERE.parent)]))
    return subprocess.Popen([sys.executable, str(HERE / "kill_target.py"), str(store), str(N_EPISODES)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _check_visible(store: Path, complete: bool) -> int:
    root = store / "ds"
    if not (root / "meta/info.json").exists():
        assert not complete
        return 0
    validate_dataset(root)
    reader = DatasetReader(root)
    ledger = read_ledger(root)
    assert sorted(ledger) == list(range(reader.num_episodes))
    keys = [ledger[e] for e in range(reader.num_episodes)]
    assert len(set(keys)) == len(keys), "an episode was committed twice"
    expected = {episode_key(i): i for i in range(N_EPISODES)}
    for e, key in enumerate(keys):
        i = expected[key]
        cols, tasks = small_episode(SCHEMA.features, 0, i, length_of(i))
        got = reader.frames(e)
        assert len(got["index"]) == length_of(i), f"episode {e} is partial"
        np.testing.assert_array_equal(got["observation.state"], cols["observation.state"])
        assert [reader.tasks[t] for t in got["task_index"]] == tasks
    if complete:
        assert keys == [episode_key(i) for i in range(N_EPISODES)]
    return reader.num_episodes


def test_sigkill_at_random_points_then_resume(tmp_path):
    # Time one undisturbed run, so kill instants cover the whole conversion.
    t0 = time.perf_counter()
    proc = _run(tmp_path / "reference")
    assert proc.wait(timeout=120) == 0, proc.stderr.read().decode()
    duration = time.perf_counter() - t0
    _check_visible(tmp_path / "reference", complete=True)

    rng = random.Random(1234)
    visible_after_kill = []
    for trial in range(TRIALS):
        store = tmp_path / f"trial-{trial}"
        # Kill once or twice before letting it finish, at instants spread over the run.
        for _ in range(1 + trial % 2):
            proc = _run(store)
            time.sleep(rng.uniform(0.0, duration))
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            visible_after_kill.append(_check_visible(store, complete=False))
        proc = _run(store)
        assert proc.wait(timeout=120) == 0, proc.stderr.read().decode()
        assert _check_visible(store, complete=True) == N_EPISODES
    # The instants must have landed both before and during committing, or the test proves little.
    assert min(visible_after_kill) < N_EPISODES and max(visible_after_kill) > 0, visible_after_kill
