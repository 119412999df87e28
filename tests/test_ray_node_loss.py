"""Conversion on a Ray cluster that loses a node: a head and two worker nodes on this machine
(Ray's own cluster utilities, each node its own raylet and worker processes); the worker node
running the first shard is removed while that shard is half written. The conversion finishes on
the other node, the store validates, and every source episode is there exactly once with the
in-process conversion's content."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from ray.cluster_utils import Cluster

from converters.oxe.convert import OxeOptions, run_oxe
from converters.ray_pool import HOLD_ONCE_ENV
from lola_data.store import DatasetReader, validate_dataset
from lola_data.store.seal import read_ledger
from oxe_helpers import fixture_dataset

NAME = "utaustin_mutex"
EPISODES = 6


def _content(root):
    r = DatasetReader(root)
    out = [(r.episode(i).tasks, r.frames(i, columns=["action"])["action"]) for i in range(r.num_episodes)]
    r.close()
    return out


def _remove_holding_node(cluster: Cluster, marker, removed: list, deadline: float) -> None:
    while not marker.exists() and time.monotonic() < deadline:
        time.sleep(0.2)
    if not marker.exists():
        return
    node_id = marker.read_text()
    node = next(n for n in cluster.worker_nodes if n.node_id == node_id)
    cluster.remove_node(node)
    removed.append(node_id)


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_conversion_survives_losing_a_worker_node(tmp_path, monkeypatch):
    src = fixture_dataset(tmp_path / "src", NAME, episodes=EPISODES, steps=3, shards=3)
    run_oxe(src, tmp_path / "local", OxeOptions(progress=False, cache=False))
    marker = tmp_path / "held"
    monkeypatch.setenv(HOLD_ONCE_ENV, str(marker))  # node processes inherit the environment
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0})  # the head only schedules
    try:
        for _ in range(2):
            cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        removed: list = []
        killer = threading.Thread(target=_remove_holding_node,
                                  args=(cluster, marker, removed, time.monotonic() + 120))
        killer.start()
        report = run_oxe(src, tmp_path / "ray", OxeOptions(progress=False, cache=False, ray=True,
                                                           ray_address=cluster.address))
        killer.join()
        nodes_left = len(cluster.worker_nodes)
    finally:
        cluster.shutdown()
    assert len(removed) == 1 and nodes_left == 1  # a node really went, mid-shard
    root = tmp_path / "ray" / NAME
    validate_dataset(root)
    assert report["skipped"] == [] and report["store_episodes"] == {NAME: EPISODES}
    assert report["episodes"] == EPISODES - 1  # the lost attempt's staged episode was kept, not written again
    keys = list(read_ledger(root).values())
    assert len(keys) == len(set(keys)) == EPISODES  # none lost, none twice
    for (tasks, actions), (want_tasks, want_actions) in zip(_content(root), _content(tmp_path / "local" / NAME),
                                                            strict=True):
        assert tasks == want_tasks and np.allclose(actions, want_actions)
