"""Distributed and resumable training on CPU: torchrun with gloo gives the one-process result;
a killed run resumes to the same losses as an uninterrupted one."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from train_helpers import TARGET, small_store
from train_helpers import run_target as _run
from lola_data.store.crash_points import CRASH_AT_ENV
from train_qwen_checkpoint import tiny_qwen_checkpoint


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return small_store(tmp_path_factory.mktemp("dist"))


def _params(out: Path) -> dict:
    state = torch.load(out / "checkpoint.pt", weights_only=False)["model"]
    return {k.removeprefix("module."): v for k, v in state.items()}


def test_two_process_ddp_equals_one_process_with_the_same_global_batch(data, tmp_path):
    store, spec = data
    _run([str(store), str(spec), str(tmp_path / "one"), "4", "ddp"])
    _run([str(store), str(spec), str(tmp_path / "two"), "4", "ddp"], nproc=2)
    a, b = _params(tmp_path / "one"), _params(tmp_path / "two")
    assert a.keys() == b.keys()
    for k in a:
        assert torch.allclose(a[k], b[k], atol=1e-5, rtol=1e-4), k


def _sharding(out: Path, world: int) -> list[dict]:
    return [json.loads((out / f"sharding-rank{r}.json").read_text()) for r in range(world)]


def test_fsdp_on_cpu_with_gloo_shards_parameters_and_optimizer_state(data, tmp_path):
    """FSDP (full sharding on one node) runs on CPU with gloo, matches DDP's losses, and really is
    FSDP2: every parameter and Adam moment is a DTensor sharded on dim 0 over the 2 ranks, each
    rank holding its part only (the parts add up to the model), with per-layer units."""
    store, spec = data
    ddp = _run([str(store), str(spec), str(tmp_path / "ddp"), "3", "ddp"], nproc=2)
    fsdp = _run([str(store), str(spec), str(tmp_path / "fsdp"), "3", "fsdp"], nproc=2)
    losses = [[float(x) for x in out.split("LOSSES")[1].split()] for out in (ddp, fsdp)]
    assert losses[0] == pytest.approx(losses[1], rel=1e-4)
    ranks = _sharding(tmp_path / "fsdp", 2)
    total = ranks[0]["global_numel"]
    assert all(r["global_numel"] == total and r["fsdp_modules"] > 1 for r in ranks)
    for r in ranks:
        assert r["dtensor_params"] == r["params"] > 0 and r["placements"] == ["(Shard(dim=0),)"], r
        assert r["mesh_sizes"] == [2] and r["local_numel"] < 0.6 * total, r
        # exp_avg and exp_avg_sq of every parameter that had a gradient (a few feed nothing)
        assert r["dtensor_moments"] == r["moments"] > r["params"], r
        assert r["moments_local_numel"] < 0.6 * r["moments_global_numel"], r
    assert sum(r["local_numel"] for r in ranks) == total
    assert sum(r["moments_local_numel"] for r in ranks) == ranks[0]["moments_global_numel"]
    plain = _sharding(tmp_path / "ddp", 2)  # the same facts under DDP: every rank holds everything
    assert all(r["dtensor_params"] == 0 and r["local_numel"] == total and r["fsdp_modules"] == 0 for r in plain)


@pytest.mark.parametrize("backbone", ["tiny", "qwen"])
def test_a_killed_run_resumes_to_the_same_losses(data, tmp_path, backbone):
    store, spec = data
    extra = ["qwen"] if backbone == "qwen" else []
    if backbone == "qwen":
        tiny_qwen_checkpoint()  # built before the runs, not inside the one that gets killed
    full = _run([str(store), str(spec), str(tmp_path / "full"), "8", "ddp", *extra])
    want = [float(x) for x in full.split("LOSSES")[1].split()]
    out = tmp_path / "killed"
    # Killed right after its second checkpoint (step 4 of 8): the resume is always exercised.
    env = dict(os.environ, **{CRASH_AT_ENV: "train.checkpoint_saved:2"})
    proc = subprocess.Popen([sys.executable, TARGET, str(store), str(spec), str(out), "8", "ddp", *extra],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    assert proc.wait(timeout=600) == -signal.SIGKILL, "the run was not killed mid-way"
    assert torch.load(out / "checkpoint.pt", weights_only=False)["step"] == 4
    resumed = _run([str(store), str(spec), str(out), "8", "ddp", *extra])
    got = [float(x) for x in resumed.split("LOSSES")[1].split()]
    assert len(got) == 8 and got == pytest.approx(want, rel=1e-6, abs=1e-9)
