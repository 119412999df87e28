"""The Qwen2.5-VL path with a real (tiny) checkpoint directory: loading through `from_pretrained`,
the tokenizer and image processor, the history as video, activation checkpointing, FSDP2."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from lola_data.train.model import LoLA, draw_noise
from train_helpers import ACTION_DIM, HORIZON, run_target, store_and_batch, tiny
from train_qwen_checkpoint import qwen_train_config, tiny_qwen_checkpoint


@pytest.fixture(scope="module")
def ckpt():
    return tiny_qwen_checkpoint()


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return store_and_batch(tmp_path_factory.mktemp("qwen"))


def _model(ckpt, checkpointing=False, **vlm):
    return LoLA(qwen_train_config(tiny(), ckpt, **vlm).model, views=3, history=25,
                activation_checkpointing=checkpointing)


def test_the_checkpoint_loads_through_from_pretrained_in_fp32(ckpt):
    stored = load_file(ckpt / "model.safetensors")
    assert {t.dtype for t in stored.values()} == {torch.bfloat16}
    model = _model(ckpt)
    own = model.vlm.model.state_dict()
    assert {t.dtype for t in own.values()} == {torch.float32}
    # saved in the hub's layout (as the 7B is), mapped by from_pretrained
    key = "model.layers.1.self_attn.k_proj.weight"
    assert torch.equal(own["language_model.layers.1.layer.inner.self_attn.k_proj.weight"], stored[key].float())
    assert type(model.vlm.inputs.tok).__name__ == "Qwen2Tokenizer"
    assert not any(k.startswith("lm_head") for k in model.state_dict())  # LoLA reads K/V, not logits


def test_the_instruction_reaches_the_keys_and_values_through_the_tokenizer(ckpt, data):
    *_, batch = data
    model = _model(ckpt).eval()
    other = dict(batch, instruction=["open the drawer slowly"] + batch["instruction"][1:])
    with torch.no_grad():
        (k1, v1), mask1 = model.vlm(batch)[0][1], model.vlm(batch)[1]
        (k2, v2), mask2 = model.vlm(other)[0][1], model.vlm(other)[1]
    args, _ = model.vlm.inputs(other, True)
    text_start = int((args["input_ids"][0] == model.vlm.inputs.ids.end).nonzero().max()) + 1
    assert not torch.allclose(k1[0, :, text_start:text_start + 3], k2[0, :, text_start:text_start + 3])
    assert not torch.allclose(v1[0, :, text_start:text_start + 3], v2[0, :, text_start:text_start + 3])
    # causal: everything before the instruction, and the other samples, are untouched
    assert torch.equal(k1[0, :, :text_start], k2[0, :, :text_start])
    n = min(k1.shape[2], k2.shape[2])
    assert torch.equal(k1[1:, :, :n], k2[1:, :, :n])
    tok = model.vlm.inputs.tok
    ids = tok("open the drawer slowly", add_special_tokens=False)["input_ids"]
    assert args["input_ids"][0, text_start:text_start + len(ids)].tolist() == ids
    assert int(mask2[0].sum()) - int(mask1[0].sum()) == len(ids) - len(tok(batch["instruction"][0])["input_ids"])


def test_pixel_values_equal_the_image_processor_s(ckpt, data):
    from transformers import AutoImageProcessor

    *_, batch = data
    model = _model(ckpt)
    args, _ = model.vlm.inputs(batch, True)
    proc = AutoImageProcessor.from_pretrained(ckpt)
    frames = [batch["images"][0, v].permute(1, 2, 0).numpy() for v in range(3)]
    want = proc(images=frames, return_tensors="pt")
    assert torch.equal(args["image_grid_thw"][:3], want["image_grid_thw"])
    got = args["pixel_values"][:want["pixel_values"].shape[0]]
    assert got.shape == want["pixel_values"].shape
    assert torch.allclose(got, want["pixel_values"].float(), atol=1e-5)
    mean = np.array(proc.image_mean)
    assert not np.allclose(mean, 0.5)  # the checkpoint's normalization, not a fixed 0.5 offset


def test_the_history_enters_as_one_video_with_the_expected_grid(ckpt, data):
    from transformers import AutoImageProcessor

    *_, batch = data
    model = _model(ckpt)
    inputs = model.vlm.inputs
    args, attention = inputs(batch, True)
    b = batch["images"].shape[0]
    assert args["video_grid_thw"].tolist() == [[13, 8, 8]] * b  # 25 frames + the last repeated, 112 px
    assert (args["input_ids"] == inputs.ids.video).sum(1).tolist() == [13 * 16] * b
    assert (args["input_ids"] == inputs.ids.image).sum(1).tolist() == [3 * 64] * b
    # temporal group 3 holds frames 6 and 7: each equals the image processor's patches of that frame
    proc = AutoImageProcessor.from_pretrained(ckpt)
    rows = args["pixel_values_videos"][:13 * 64].view(13, 64, 3, 2, 14, 14)
    for t, frame in ((0, 6), (1, 7)):
        image = proc(images=[batch["history"][0, frame].permute(1, 2, 0).numpy()], return_tensors="pt")
        want = image["pixel_values"].view(64, 3, 2, 14, 14)[:, :, 0]
        assert torch.allclose(rows[3, :, :, t], want, atol=1e-5)
    assert torch.equal(rows[12, :, :, 0], rows[12, :, :, 1])  # the odd 25th frame completes its pair
    # the model's rope index: video groups advance in time, at the history's spacing
    assert args["second_per_grid_ts"][0] == pytest.approx(2 * float(batch["history_dt"][0, -1] - batch["history_dt"][0, -2]))
    video = args["input_ids"][0] == inputs.ids.video
    t_pos = args["position_ids"][0, 0, video].view(13, 16)[:, 0]
    assert (t_pos[1:] >= t_pos[:-1]).all() and t_pos[-1] > t_pos[0]
    # groups that lie wholly before the episode start are not attended
    short = int(np.argmin(batch["history_mask"].sum(1).numpy()))
    real_groups = batch["history_mask"][short, 1::2].sum() + batch["history_mask"][short, -1]  # pair ends
    assert attention[short, video].view(13, 16)[:, 0].sum() == real_groups.clamp(max=13)
    images_mode = _model(ckpt, history_as="images").vlm.inputs(batch, True)[0]
    assert "pixel_values_videos" not in images_mode
    assert (images_mode["input_ids"] == inputs.ids.image).sum(1).tolist() == [3 * 64 + 25 * 16] * b


def test_activation_checkpointing_recomputes_every_vlm_layer(ckpt, data):
    from transformers.models.qwen2_5_vl.modeling_qwen2_5_vl import Qwen2_5_VLDecoderLayer, Qwen2_5_VLVisionBlock

    *_, batch = data
    noise, t = draw_noise(batch["global_index"], 0, 0, HORIZON, ACTION_DIM)
    calls = {}
    for on in (False, True):
        model = _model(ckpt, checkpointing=on)
        layers = [m for m in model.modules() if isinstance(m, (Qwen2_5_VLDecoderLayer, Qwen2_5_VLVisionBlock))]
        counts = [0] * len(layers)
        for i, layer in enumerate(layers):
            layer.register_forward_pre_hook(lambda *_, i=i: counts.__setitem__(i, counts[i] + 1))
        err, _ = model(batch, noise, t)
        err.backward()
        calls[on] = counts
    assert calls[False] == [1] * 4  # 2 decoder layers, 2 vision blocks (views and video in one call)
    assert calls[True] == [2] * 4  # each forward again, recomputed in backward


def test_fsdp2_over_a_bf16_checkpoint_matches_ddp(ckpt, data, tmp_path):
    store, spec, _ = data
    ddp = run_target([str(store), str(spec), str(tmp_path / "ddp"), "2", "ddp", "qwen"], nproc=2)
    fsdp = run_target([str(store), str(spec), str(tmp_path / "fsdp"), "2", "fsdp", "qwen"], nproc=2)
    # 2 decoder layers + 2 vision blocks + 2 state + 2 expert blocks + 2 embeddings + the root
    assert "fsdp: 11 units" in fsdp
    losses = [[float(x) for x in out.split("LOSSES")[1].split()] for out in (ddp, fsdp)]
    assert losses[0] == pytest.approx(losses[1], rel=1e-4)
    log = json.loads((tmp_path / "fsdp" / "train_log.json").read_text())
    assert log["config"]["model"]["vlm"]["pretrained"] == str(ckpt)
