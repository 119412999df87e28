"""The paper's switches and fine-tuning: --no-state, --init-from, the memory plan."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch

from lola_data.cli import main
from lola_data.stream import StreamPlan
from lola_data.train.config import load_config
from lola_data.train.model import LoLA, draw_noise
from lola_data.train.plan import memory_plan, parse_bytes
from lola_data.train.trainer import train
from train_helpers import ACTION_DIM, HORIZON, store_and_batch, tiny


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return store_and_batch(tmp_path_factory.mktemp("switches"))


def test_without_state_the_prediction_ignores_the_state(data):
    *_, batch = data
    noise, t = draw_noise(batch["global_index"], 0, 0, HORIZON, ACTION_DIM)
    other = dict(batch, state=batch["state"] + 5.0)
    for use_state in (True, False):
        cfg = tiny()
        torch.manual_seed(0)
        model = LoLA(replace(cfg.model, use_state=use_state)).eval()
        with torch.no_grad():
            a, b = model(batch, noise, t)[0], model(other, noise, t)[0]
        assert torch.equal(a, b) != use_state


def test_init_from_loads_the_weights_but_not_the_run_state(data, tmp_path):
    store, spec, _ = data
    train(tiny(steps=4), store, spec, tmp_path / "pre", log=lambda *_: None)
    pre = torch.load(tmp_path / "pre" / "checkpoint.pt", weights_only=False)
    lines = []
    tuned = train(tiny(steps=2), store, spec, tmp_path / "tuned", init=tmp_path / "pre", log=lines.append)
    assert f"initialized the model from {tmp_path / 'pre'}" in lines
    assert len(tuned.losses) == 2  # a fresh schedule and stream, from step 0
    # step 1 of the fine-tune starts at the pretrained weights: its first loss equals the
    # pretrained model's loss on that batch, not a fresh model's
    model = LoLA(tiny().model)
    model.load_state_dict(pre["model"])
    plan = StreamPlan(store, spec, 8)  # the trainer's stream, on the spec's seed
    batch = plan.assembler.batch(plan.schedule.rows(0))
    noise, t = draw_noise(batch["global_index"], plan.seed, 0, HORIZON, ACTION_DIM)
    with torch.no_grad():
        err, n = model(batch, noise, t)
    assert tuned.losses[0] == pytest.approx(float(err / n), rel=1e-5)


def test_init_from_a_different_model_is_a_one_line_error(data, tmp_path, capsys):
    store, spec, _ = data
    train(tiny(steps=1), store, spec, tmp_path / "pre", log=lambda *_: None)
    cfg = tmp_path / "wide.yaml"
    cfg.write_text("model:\n  state_dim: 6\n  action: {horizon: 8, dim: 4, hidden: 32, heads: 2}\nglobal_batch: 8\n")
    assert main(["train", "--config", str(cfg), "--store", str(store), "--spec", str(spec), "--out",
                 str(tmp_path / "x"), "--steps", "1", "--init-from", str(tmp_path / "pre")]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("lola-data: error: ") and "checkpoint.pt: the run's model does not match" in err
    assert "shapes differ: expert." in err
    # resuming a run under another model config is the same one line, not torch's list of mismatches
    assert main(["train", "--config", str(cfg), "--store", str(store), "--spec", str(spec), "--out",
                 str(tmp_path / "pre"), "--steps", "2"]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("lola-data: error: ") and "checkpoint.pt: the run's model does not match" in err


def test_the_memory_plan_of_the_paper_s_run(capsys):
    cfg = load_config("lola-10b")
    plan = memory_plan(cfg, 32, 8, parse_bytes("40GiB"))
    items = dict(plan.lines)
    params = sum(p for k, p in items.items() if k.startswith("parameters"))
    assert params == pytest.approx(4 * 8.78e9 / 8, rel=0.01)  # fp32, sharded over a node's 8 GPUs
    assert items["optimizer: AdamW moments (fp32 shard)"] == 2 * params
    assert 1 <= plan.largest_fit < 40
    bigger = memory_plan(cfg, 32, 8, parse_bytes("80GiB"))
    assert bigger.largest_fit > plan.largest_fit
    frozen = memory_plan(replace(cfg, model=replace(cfg.model, freeze_vlm=True)), 32, 8, parse_bytes("40GiB"))
    assert dict(frozen.lines)["gradients (fp32 shard)"] < 0.2 * dict(plan.lines)["gradients (fp32 shard)"]
    assert main(["train", "--config", "lola-10b", "--plan", "--gpus", "32", "--gpus-per-node", "8",
                 "--gpu-memory", "40GiB"]) == 0
    out = capsys.readouterr().out
    assert "32 GPUs (4 nodes x 8)" in out and f"largest micro-batch that fits: {plan.largest_fit}" in out
    assert "tokens per sample: " in out and "history 210" in out  # 13 video groups x 16 + markers
    assert main(["train", "--config", "lola-10b", "--plan", "--gpu-memory", "forty"]) == 1
    assert "--gpu-memory 'forty'" in capsys.readouterr().err


def test_a_missing_vlm_checkpoint_is_a_one_line_error(data, tmp_path, capsys):
    store, spec, _ = data
    cfg = tmp_path / "qwen.yaml"
    cfg.write_text("model:\n  vlm: {kind: qwen2_5_vl}\n  state_dim: 6\n  action: {horizon: 8, dim: 4}\n"
                   "global_batch: 8\n")
    missing = tmp_path / "no-such-checkpoint"
    assert main(["train", "--config", str(cfg), "--vlm", str(missing), "--store", str(store), "--spec", str(spec),
                 "--out", str(tmp_path / "run"), "--steps", "1"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith(f"lola-data: error: {missing}: cannot load a Qwen2.5-VL checkpoint")
    assert main(["train", "--config", "tiny", "--vlm", str(missing), "--params"]) == 1
    assert "need a qwen2_5_vl backbone" in capsys.readouterr().err


def test_a_mistyped_history_as_in_a_config_is_a_one_line_error(tmp_path, capsys):
    cfg = tmp_path / "typo.yaml"
    cfg.write_text("model:\n  vlm: {kind: qwen2_5_vl, history_as: vidoe}\n")
    assert main(["train", "--config", str(cfg), "--plan"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "typo.yaml: model.vlm.history_as: one of video, images, not 'vidoe'" in err
