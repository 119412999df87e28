"""SALR and the model, shape by shape, for both backbones; overfitting; sampling; ablations."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from lola_data.stream import StreamPlan
from lola_data.train.config import load_config
from lola_data.train.model import LoLA, draw_noise
from lola_data.train.report import parameter_report
from lola_data.train.salr import SALR
from lola_data.train.trainer import train
from train_helpers import ACTION_DIM, HORIZON, store_and_batch, tiny
from train_qwen_checkpoint import qwen_train_config, tiny_qwen_checkpoint


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return store_and_batch(tmp_path_factory.mktemp("train"))


def test_salr_tensors_follow_the_formulas():
    b, n_s, n_v, n_a, t, h = 2, 3, 2, 4, 5, 8
    salr = SALR(n_s, n_v, n_a, h)
    with torch.no_grad():
        salr.mask_k.normal_()
        salr.mask_v.normal_()
    q, k, v = torch.randn(b, n_s, h), torch.randn(b, n_v, t, h), torch.randn(b, n_v, t, h)
    k_star, v_star = salr.expand(q, k, v)
    assert k_star.shape == v_star.shape == (b, n_s * n_v, t, h)
    for s in range(n_s):
        for j in range(n_v):
            row = s * n_v + j
            assert torch.allclose(k_star[:, row], q[:, s, None, :] * k[:, j] * salr.mask_k[row])
            assert torch.allclose(v_star[:, row], q[:, s, None, :] * v[:, j] * salr.mask_v[row])
    k_a, v_a = salr(q, k, v)
    assert k_a.shape == v_a.shape == (b, n_a, t, h)
    assert torch.allclose(k_a, torch.einsum("bjth,aj->bath", k_star, salr.compress_k), atol=1e-6)


@pytest.mark.parametrize("backbone", ["tiny", "qwen2_5_vl"])
def test_every_layer_gives_kv_of_the_right_shapes_for_both_backbones(data, backbone):
    _, _, batch = data
    cfg = tiny() if backbone == "tiny" else qwen_train_config(tiny(), tiny_qwen_checkpoint())
    model = LoLA(cfg.model, views=3, history=25)
    kv, mask = model.vlm(batch)
    b, t = mask.shape
    assert len(kv) == cfg.model.vlm.layers
    for k, v in kv:  # the VLM's own per-layer cache: [B, N_v, T, H]
        assert k.shape == v.shape == (b, cfg.model.vlm.kv_heads, t, cfg.model.vlm.head_dim)
    q_r = model.state(batch["state"], batch["state_mask"])
    assert [q.shape for q in q_r] == [(b, cfg.model.state.heads, cfg.model.vlm.head_dim)] * cfg.model.state.layers
    adapted, key_mask = model.encode(batch)
    for k_a, v_a in adapted:
        assert k_a.shape == v_a.shape == (b, cfg.model.action.kv_heads, t, cfg.model.vlm.head_dim)
    noise, tt = draw_noise(batch["global_index"], 0, 0, HORIZON, ACTION_DIM)
    err, count = model(batch, noise, tt)
    err.backward()
    assert torch.isfinite(err) and count == batch["action_mask"].sum()
    assert all(p.grad is not None for p in model.adapters.parameters())


def test_tiny_overfits_one_batch_and_samples_it_back(data, tmp_path):
    store, spec, _ = data
    cfg = tiny(steps=250, lr=3e-3)
    result = train(cfg, store, spec, tmp_path / "run", overfit=True, log=lambda *_: None)
    first, last = np.mean(result.losses[:5]), np.mean(result.losses[-5:])
    assert first / last >= 10, (first, last)
    model = LoLA(cfg.model)
    model.load_state_dict(torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)["model"])
    plan = StreamPlan(store, spec, cfg.global_batch, seed=cfg.seed)
    batch = plan.assembler.batch(plan.schedule.rows(0))
    noise, _ = draw_noise(batch["global_index"], 123, 0, HORIZON, ACTION_DIM)  # noise it never trained on
    actions = model.eval().sample(batch, noise, steps=10)
    assert actions.shape == (8, HORIZON, ACTION_DIM)
    m = batch["action_mask"]
    mse = float((((actions - batch["actions"]) ** 2) * m).sum() / m.sum())
    spread = float(((batch["actions"] ** 2) * m).sum() / m.sum())
    assert mse < 0.1 * spread, (mse, spread)


def test_training_loss_falls_on_the_mixture_and_ablations_run(data, tmp_path):
    store, spec, _ = data
    result = train(tiny(steps=30), store, spec, tmp_path / "mix", log=lambda *_: None)
    assert np.mean(result.losses[-5:]) < np.mean(result.losses[:5])
    assert set(result.dataset_counts) == {"arm", "duo"}
    assert (tmp_path / "mix" / "loss.png").exists()
    for flag in ("salr", "history"):
        cfg = tiny(steps=2)
        cfg = replace(cfg, model=replace(cfg.model, **{flag: False}))
        assert len(train(cfg, store, spec, tmp_path / flag, log=lambda *_: None).losses) == 2
    frozen = tiny(steps=2)
    frozen = replace(frozen, model=replace(frozen.model, freeze_vlm=True))
    model = LoLA(frozen.model)
    assert not any(p.requires_grad for p in model.vlm.parameters())


def test_lola_10b_builds_on_the_meta_device_at_about_10b_parameters():
    report = parameter_report(load_config("lola-10b").model)
    # Qwen2.5-VL-7B with its vision tower, without the LM head (152064 x 3584 = 545 M)
    assert report["vlm"] == 8_292_166_656 - 152_064 * 3_584
    assert report["state_transformer"] > 2e8 and report["action_expert"] > 4e8
    assert 8.5e9 < report["total"] < 11e9, report


def test_a_damaged_checkpoint_is_a_one_line_error(data, tmp_path, capsys):
    from lola_data.cli import main

    store, spec, _ = data
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "checkpoint.pt").write_bytes(b"not a checkpoint")
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text("model:\n  state_dim: 6\n  action: {horizon: 8, dim: 4}\nglobal_batch: 8\n")
    assert main(["train", "--config", str(cfg), "--store", str(store), "--spec", str(spec), "--out",
                 str(tmp_path / "run"), "--steps", "1"]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("lola-data: error: ") and "checkpoint.pt: not a readable checkpoint" in err
