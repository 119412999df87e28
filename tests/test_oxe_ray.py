"""Shard jobs on a local Ray cluster: a worker killed mid-shard is retried, nothing is duplicated,
and the store equals the in-process conversion episode for episode."""

from __future__ import annotations

import numpy as np

from converters.oxe.convert import OxeOptions, run_oxe
from converters.ray_pool import KILL_ONCE_ENV
from lola_data.store import DatasetReader, validate_dataset
from oxe_helpers import fixture_dataset

NAME = "utaustin_mutex"  # two 128x128 cameras, BGR, clip+invert gripper


def _content(root):
    r = DatasetReader(root)
    out = [(r.episode(i).tasks, r.frames(i, columns=["action"])["action"].tolist(),
            r.video_frames(i, "observation.images.wrist", [0])[0].mean()) for i in range(r.num_episodes)]
    r.close()
    return out


def test_ray_conversion_survives_a_killed_worker_and_matches_in_process(tmp_path, monkeypatch):
    src = fixture_dataset(tmp_path / "src", NAME, episodes=8, steps=3, shards=4)
    run_oxe(src, tmp_path / "local", OxeOptions(progress=False, cache=False))
    marker = tmp_path / "killed"
    monkeypatch.setenv(KILL_ONCE_ENV, str(marker))
    report = run_oxe(src, tmp_path / "ray", OxeOptions(progress=False, cache=False, ray=True, workers=2))
    assert marker.exists()  # a worker really died mid-shard
    root = tmp_path / "ray" / NAME
    validate_dataset(root)
    assert not list((tmp_path / "ray" / ".staging" / NAME / "episodes").glob("ep-*"))  # all sealed
    assert report["skipped"] == [] and report["store_episodes"] == {NAME: 8}
    ray_content, local_content = _content(root), _content(tmp_path / "local" / NAME)
    assert len(ray_content) == 8
    for a, b in zip(ray_content, local_content):
        assert a[0] == b[0] and np.allclose(a[1], b[1]) and abs(a[2] - b[2]) < 1e-6
