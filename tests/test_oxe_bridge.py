"""The real BridgeData V2 sample converts: real instructions, Bridge's documented action
standardization (computed here independently from the tfds-decoded source), real images."""

from __future__ import annotations

import numpy as np
import pytest
import tensorflow_datasets as tfds

from converters.oxe.convert import OxeOptions, run_oxe
from converters.oxe.tfrecord import read_records
from helpers import psnr
from lola_data.cli import main
from lola_data.store import DatasetReader, validate_dataset
from oxe_helpers import BRIDGE

SOURCE_PSNR_DB = 30.0  # AV1 crf 30 (LeRobot's default) on these 64x64 frames


def _source_episodes():
    features = tfds.builder_from_directory(str(BRIDGE)).info.features
    shard = BRIDGE / "bridge_dataset-train.tfrecord-00000-of-00001"
    return [features.deserialize_example_np(p) for p in read_records(shard)]


def _expected(episode) -> dict:
    steps = list(episode["steps"])
    state = np.stack([s["observation"]["state"] for s in steps]).astype(np.float32)
    action = np.stack([s["action"] for s in steps]).astype(np.float32)
    grip = action[:, 6].copy()
    for i in range(len(grip) - 1, -1, -1):  # Octo's binarize: decisive values, in-between copy the next one
        if 0.05 <= grip[i] <= 0.95:
            grip[i] = grip[i + 1] if i + 1 < len(grip) else grip[i]
        else:
            grip[i] = 1.0 if grip[i] > 0.95 else 0.0
    movement = state[1:, :6] - state[:-1, :6]  # relabel from consecutive states; the last step has no next
    return {"action": np.concatenate([movement, grip[:-1, None]], 1), "state": state[:-1],
            "tasks": [s["language_instruction"].decode() for s in steps][:-1],
            "primary": np.stack([s["observation"]["image_0"] for s in steps])[:-1],
            "secondary": np.stack([s["observation"]["image_1"] for s in steps])[:-1]}


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    out = tmp_path_factory.mktemp("bridge") / "store"
    run_oxe(BRIDGE, out, OxeOptions(progress=False))
    return out


def test_bridge_converts_with_real_instructions_actions_and_images(store):
    root = store / "bridge_dataset"
    validate_dataset(root)
    r = DatasetReader(root)
    source = _source_episodes()
    assert r.num_episodes == 25 and len(source) == 25
    assert len(set(r.tasks)) == 4
    for i, episode in enumerate(source):
        want = _expected(episode)
        ep = r.episode(i)
        assert ep.length == len(want["tasks"]) == 9
        cols = r.frames(i, columns=["action", "observation.state", "task_index"])
        assert np.allclose(cols["action"], want["action"], atol=1e-6)
        assert np.array_equal(cols["observation.state"], want["state"])
        assert [r.tasks[t] for t in cols["task_index"]] == want["tasks"]
        for view in ("primary", "secondary"):
            got = r.video_frames(i, f"observation.images.{view}", np.arange(ep.length))
            assert psnr(got, want[view]) >= SOURCE_PSNR_DB, (i, view)
    r.close()


def test_rerun_resumes_without_rewriting(store, capsys):
    before = sorted(p.stat().st_mtime_ns for p in (store / "bridge_dataset").rglob("*.parquet"))
    assert main(["convert", "oxe", str(BRIDGE.parents[1]), "--out", str(store), "--datasets", "bridge_orig"]) == 0
    assert "already complete: the store holds every episode asked for (bridge_dataset: 25 episodes)" in capsys.readouterr().out
    assert sorted(p.stat().st_mtime_ns for p in (store / "bridge_dataset").rglob("*.parquet")) == before


def test_max_episodes_and_the_sampling_cache(tmp_path, store):
    run_oxe(BRIDGE, tmp_path / "s", OxeOptions(progress=False, max_episodes=7))
    r = DatasetReader(tmp_path / "s" / "bridge_dataset")
    assert r.num_episodes == 7
    assert (store / "bridge_dataset" / "lola" / "cache" / "manifest.json").exists()
