"""SIGKILL a converting process, at random instants and at named points inside seals and
cleanups, with the machine under load: the store stays valid, no partial episode is ever
visible, and re-running the same command ends with exactly the expected episodes."""

from __future__ import annotations

import collections
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import small_episode
from kill_target import SCHEMA, length_of
from lola_data.store import DatasetReader, validate_dataset
from lola_data.store import layout
from lola_data.store.crash_points import CRASH_AT_ENV, TRACE_ENV
from lola_data.store.seal import read_ledger
from lola_data.store.staging import episode_dir_name
from lola_data.store.writer import episode_key

N_EPISODES = 10
RANDOM_TRIALS = 16
HERE = Path(__file__).parent
# Points inside a seal and its cleanup, and how many times each is reached before the kill.
AIMED = [("seal.locked", 2), ("seal.before_exchange", 1), ("seal.exchanged", 1), ("seal.exchanged", 3),
         ("seal.cleanup", 1), ("seal.cleanup", 2), ("remove_tree.renamed", 1), ("remove_tree.renamed", 4),
         ("stage.committed", 3)]


def _run(store: Path, **env: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), str(HERE.parent)]), **env)
    return subprocess.Popen([sys.executable, str(HERE / "kill_target.py"), str(store), str(N_EPISODES)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _finish(store: Path) -> None:
    proc = _run(store)
    assert proc.wait(timeout=180) == 0, proc.stderr.read().decode()
    assert _check_visible(store, complete=True) == N_EPISODES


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
        assert not list(store.glob("**/.trash-*")), "a removal was left half done"
    return reader.num_episodes


@pytest.fixture
def busy_machine():
    """A competing process that keeps one core busy, as CI's other jobs would."""
    # Bounded, and gone with its parent, so an interrupted test run never leaves it spinning.
    loop = ("import os, time\nparent, end = os.getppid(), time.monotonic() + 600\n"
            "while os.getppid() == parent and time.monotonic() < end: pass")
    hog = subprocess.Popen([sys.executable, "-c", loop])
    yield
    hog.kill()
    hog.wait()


def test_sigkill_at_random_points_under_load_then_resume(tmp_path, busy_machine):
    t0 = time.perf_counter()
    proc = _run(tmp_path / "reference")
    assert proc.wait(timeout=180) == 0, proc.stderr.read().decode()
    duration = time.perf_counter() - t0
    _check_visible(tmp_path / "reference", complete=True)

    rng = random.Random(1234)
    visible_after_kill, landed = [], collections.Counter()
    for trial in range(RANDOM_TRIALS):
        store = tmp_path / f"trial-{trial}"
        for _ in range(1 + trial % 2):  # once or twice before letting it finish
            trace = tmp_path / f"trace-{trial}-{len(visible_after_kill)}"
            proc = _run(store, **{TRACE_ENV: str(trace)})
            time.sleep(rng.uniform(0.0, duration))
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            points = trace.read_text().split() if trace.exists() else []
            landed[f"after {points[-1]}" if points else "before the first commit"] += 1
            visible_after_kill.append(_check_visible(store, complete=False))
        _finish(store)
    report = {"random_kills": len(visible_after_kill), "landed": dict(landed), "visible": visible_after_kill}
    (tmp_path / "kill-report.json").write_text(json.dumps(report, indent=1))
    print("kill report:", json.dumps(report))
    # The instants must have landed both before and during committing, or the test proves little.
    assert min(visible_after_kill) < N_EPISODES and max(visible_after_kill) > 0, report
    assert len(landed) >= 3, report


@pytest.mark.parametrize("point,nth", AIMED, ids=[f"{p}:{n}" for p, n in AIMED])
def test_sigkill_inside_seals_and_cleanups_then_resume(tmp_path, point, nth):
    store = tmp_path / "store"
    proc = _run(store, **{CRASH_AT_ENV: f"{point}:{nth}"})
    assert proc.wait(timeout=180) == -signal.SIGKILL, f"the run never reached {point} {nth} times"
    _check_visible(store, complete=False)
    _finish(store)


def test_half_deleted_staged_episode_from_an_older_run_is_cleared(tmp_path):
    """A staged folder that lost its manifest (deleted file by file, then killed) no longer blocks resuming."""
    store = tmp_path / "store"
    proc = _run(store, **{CRASH_AT_ENV: "seal.locked:2"})
    proc.wait(timeout=180)
    episodes = layout.staging_dir(store, "ds") / "episodes"
    half = episodes / episode_dir_name("a half-deleted episode")
    half.mkdir(parents=True)
    (half / "frames.parquet").write_bytes(b"PAR1")
    _finish(store)
    assert not half.exists()
