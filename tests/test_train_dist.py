"""Distributed and resumable training on CPU: torchrun with gloo gives the one-process result;
a killed run resumes to the same losses as an uninterrupted one."""

from __future__ import annotations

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


def test_fsdp_on_cpu_with_gloo(data, tmp_path):
    """FSDP (full sharding on one node) runs on CPU with gloo and matches DDP's losses."""
    store, spec = data
    ddp = _run([str(store), str(spec), str(tmp_path / "ddp"), "3", "ddp"], nproc=2)
    fsdp = _run([str(store), str(spec), str(tmp_path / "fsdp"), "3", "fsdp"], nproc=2)
    losses = [[float(x) for x in out.split("LOSSES")[1].split()] for out in (ddp, fsdp)]
    assert losses[0] == pytest.approx(losses[1], rel=1e-4)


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
