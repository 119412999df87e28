"""A global batch is split evenly over the ranks: one the world size does not divide is a
one-line error from `mix` and from `train` (before a process group is joined), never a floor."""

from __future__ import annotations

from pathlib import Path

import pytest

from lola_data.cache import build_store_cache
from lola_data.cli import main
from stream_helpers import write_indexed

SPEC = str(Path(__file__).parents[1] / "mixtures" / "pretrain.yaml")


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("split") / "store"
    write_indexed(root, "bridge_orig", [20, 9], ("primary", "wrist"))
    build_store_cache(root, progress=False)
    return root


def _stderr_lines(capsys) -> list[str]:
    return [x for x in capsys.readouterr().err.splitlines() if not x.startswith("lola-data: warning:")]


def test_mix_refuses_a_global_batch_the_world_size_does_not_divide_in_one_line(store, capsys):
    args = ["mix", "--spec", SPEC, "--store", str(store), "--allow-missing", "--samples", "60", "--index-only"]
    assert main([*args, "--batch-size", "30", "--world-size", "4", "--rank", "1"]) == 1
    assert _stderr_lines(capsys) == ["lola-data: error: global batch 30 does not divide by world size 4"]
    assert main([*args, "--batch-size", "32", "--world-size", "4", "--rank", "1"]) == 0  # 8 per rank


def test_train_refuses_it_before_joining_a_process_group(store, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("WORLD_SIZE", "3")  # as torchrun sets it; no rendezvous is ever reached
    monkeypatch.delenv("TORCHELASTIC_RUN_ID", raising=False)
    rc = main(["train", "--config", "tiny", "--store", str(store), "--spec", SPEC, "--out", str(tmp_path / "run"),
               "--batch-size", "16", "--steps", "1"])
    lines = _stderr_lines(capsys)
    assert rc == 1 and len(lines) == 1, lines
    assert lines[0].startswith("lola-data: error: global batch 16 (--batch-size or the config's global_batch) "
                               "does not divide by the world size 3")
