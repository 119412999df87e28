"""A LoLA batch as Qwen2.5-VL reads it: the checkpoint's tokenizer, its image processor's
normalization and patch layout, and the model's own 3D rope index.

Prompt layout (Qwen's chat template with one user turn, vision first):

    <|im_start|>system\\nYou are a helpful assistant.<|im_end|>\\n<|im_start|>user\\n
    <|vision_start|><|image_pad|> x n_view <|vision_end|>        one per current view, spec order
    <|vision_start|><|video_pad|> x n_video <|vision_end|>       the history, oldest frame first
    {instruction}<|im_end|>\\n<|im_start|>assistant\\n

The history is one video: frames are grouped in pairs (the checkpoint's `temporal_patch_size`)
and an odd count is completed by repeating the last (the anchor) frame, as Qwen's video
processor does, so 25 frames give 13 temporal groups. With `history_as: images` every frame is
its own image (repeated over the temporal patch, as the image processor does): twice the tokens.
Masked inputs keep their place in the sequence (so every sample has the same vision layout and
rope positions) and are excluded from attention: a view the dataset lacks, a video group whose
frames all lie before the episode start, the padding after a short instruction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from lola_data.errors import LolaDataError

SYSTEM = "<|im_start|>system\nYou are a helpful assistant.<|im_end|>\n<|im_start|>user\n"
ASSISTANT = "<|im_end|>\n<|im_start|>assistant\n"


def smart_resize(height: int, width: int, factor: int, min_pixels: int, max_pixels: int) -> tuple[int, int]:
    """The size Qwen's image processor resizes a frame to (its `smart_resize`)."""
    h, w = round(height / factor) * factor, round(width / factor) * factor
    if h * w > max_pixels:
        beta = math.sqrt(height * width / max_pixels)
        h, w = max(factor, math.floor(height / beta / factor) * factor), max(factor, math.floor(width / beta / factor) * factor)
    elif h * w < min_pixels:
        beta = math.sqrt(min_pixels / (height * width))
        h, w = math.ceil(height * beta / factor) * factor, math.ceil(width * beta / factor) * factor
    return h, w


@dataclass(frozen=True)
class PixelSpec:
    """What the checkpoint's preprocessor config says about pixels."""

    mean: tuple[float, float, float]
    std: tuple[float, float, float]
    rescale: float
    patch: int
    merge: int
    temporal: int
    min_pixels: int
    max_pixels: int

    @classmethod
    def from_processor(cls, proc) -> "PixelSpec":
        size = proc.size
        get = size.get if isinstance(size, dict) else lambda k: getattr(size, k, None)
        return cls(tuple(proc.image_mean), tuple(proc.image_std), float(proc.rescale_factor) if proc.do_rescale else 1.0,
                   proc.patch_size, proc.merge_size, proc.temporal_patch_size,
                   int(get("shortest_edge")), int(get("longest_edge")))

    def grid(self, side: int) -> int:
        """Patches per side of a square `side` px frame; the processor must not resize it."""
        factor = self.patch * self.merge
        target = smart_resize(side, side, factor, self.min_pixels, self.max_pixels)
        if target != (side, side):
            raise LolaDataError(f"the checkpoint's image processor would resize {side}x{side} frames to "
                                f"{target[0]}x{target[1]}; use a spec image/history size that is a multiple of "
                                f"{factor} within its pixel limits")
        return side // self.patch

    def normalize(self, frames: torch.Tensor) -> torch.Tensor:
        """uint8 [..., 3, H, W] -> float32 rescaled and normalized per channel."""
        mean = torch.tensor(self.mean, dtype=torch.float32, device=frames.device)[:, None, None]
        std = torch.tensor(self.std, dtype=torch.float32, device=frames.device)[:, None, None]
        return (frames.float() * self.rescale - mean) / std

    def patchify(self, frames: torch.Tensor) -> tuple[torch.Tensor, tuple[int, int, int]]:
        """Normalized [B, N, 3, S, S] (one clip of N frames per sample) -> [B, groups * g * g, 3*T*p*p] in
        the processor's order, and the (t, h, w) grid. N is completed to a multiple of the temporal
        patch by repeating the last frame (an image is N = 1)."""
        b, n, c, s, _ = frames.shape
        p, m, tp = self.patch, self.merge, self.temporal
        g = self.grid(s)
        if pad := -n % tp:
            frames = torch.cat([frames, frames[:, -1:].expand(b, pad, c, s, s)], 1)
        t = frames.shape[1] // tp
        x = frames.reshape(b, t, tp, c, g // m, m, p, g // m, m, p).permute(0, 1, 4, 7, 5, 8, 3, 2, 6, 9)
        return x.reshape(b, t * g * g, c * tp * p * p), (t, g, g)


@dataclass(frozen=True)
class TokenIds:
    image: int
    video: int
    start: int
    end: int
    pad: int


@dataclass(frozen=True)
class TokenBudget:
    """Tokens per sample in the language model's sequence."""

    views: int  # all current views, with their start/end markers
    history: int
    template: int  # system prompt, turn markers
    instruction: int  # at most this many (the planning figure; instructions are never cut)
    vision_patches: int  # tokens the vision encoder runs on (before the 2x2 merge)

    @property
    def total(self) -> int:
        return self.views + self.history + self.template + self.instruction


def budget(pix: PixelSpec, views: int, history: int, image_size: int, history_size: int, history_as: str,
           template: int, instruction: int) -> TokenBudget:
    view_grid, hist_grid = image_size // pix.patch, history_size // pix.patch
    per_view = view_grid ** 2 // pix.merge ** 2
    if history == 0:
        clips, hist_patches = 0, 0
    elif history_as == "video":
        clips, hist_patches = 1, math.ceil(history / pix.temporal) * hist_grid ** 2
    else:
        clips, hist_patches = history, history * hist_grid ** 2
    return TokenBudget(views=views * (per_view + 2), history=hist_patches // pix.merge ** 2 + 2 * clips,
                       template=template, instruction=instruction,
                       vision_patches=views * view_grid ** 2 + hist_patches)


class QwenInputs:
    """Turns a stream batch into the keyword arguments of `Qwen2_5_VLModel.forward`."""

    def __init__(self, tokenizer, pix: PixelSpec, ids: TokenIds, history_as: str, rope_index):
        if history_as not in ("video", "images"):
            raise LolaDataError(f"history_as must be video or images, not {history_as!r}")
        self.tok, self.pix, self.ids, self.history_as, self.rope_index = tokenizer, pix, ids, history_as, rope_index
        self.system = tokenizer(SYSTEM, add_special_tokens=False)["input_ids"]
        self.assistant = tokenizer(ASSISTANT, add_special_tokens=False)["input_ids"]

    @property
    def template_tokens(self) -> int:
        return len(self.system) + len(self.assistant)

    def _clip(self, frames: torch.Tensor, token: int, real: torch.Tensor):
        """One image/video per sample: patches, grid, its token ids and their attention [B, n]."""
        patches, grid = self.pix.patchify(self.pix.normalize(frames))
        n = grid[0] * grid[1] * grid[2] // self.pix.merge ** 2
        b = frames.shape[0]
        ids = [self.ids.start] + [token] * n + [self.ids.end]
        per_group = n // grid[0]
        marker = real.any(1, keepdim=True)
        attn = torch.cat([marker, real.repeat_interleave(per_group, 1), marker], 1)
        return patches, grid, torch.tensor(ids).expand(b, -1), attn

    def __call__(self, batch: dict, use_history: bool) -> tuple[dict, torch.Tensor]:
        images, device = batch["images"], batch["images"].device
        b = images.shape[0]
        img_patches, img_grids, vid_patches, vid_grids, parts, attn = [], [], [], [], [], []
        for v in range(images.shape[1]):
            pt, grid, ids, a = self._clip(images[:, v, None], self.ids.image, batch["image_mask"][:, v, None])
            img_patches.append(pt), img_grids.append(grid), parts.append(ids), attn.append(a)
        seconds = None
        if use_history:
            hist, hmask = batch["history"], batch["history_mask"]
            if self.history_as == "video":
                tp, n = self.pix.temporal, hist.shape[1]
                groups = torch.cat([hmask, hmask[:, -1:].expand(b, -n % tp)], 1).view(b, -1, tp).any(-1)
                pt, grid, ids, a = self._clip(hist, self.ids.video, groups)
                vid_patches.append(pt), vid_grids.append(grid), parts.append(ids), attn.append(a)
                dt = batch["history_dt"]
                spacing = (dt[:, -1] - dt[:, 0]) / max(n - 1, 1)
                seconds = (spacing * tp).float()
            else:
                for i in range(hist.shape[1]):
                    pt, grid, ids, a = self._clip(hist[:, i, None], self.ids.image, hmask[:, i, None])
                    img_patches.append(pt), img_grids.append(grid), parts.append(ids), attn.append(a)
        vision_ids, vision_attn = torch.cat(parts, 1), torch.cat(attn, 1).to(device)
        texts = [self.tok(s, add_special_tokens=False)["input_ids"] + self.assistant for s in batch["instruction"]]
        width = max(len(t) for t in texts)
        text = torch.full((b, width), self.ids.pad, dtype=torch.long)
        text_attn = torch.zeros(b, width, dtype=torch.bool)
        for i, t in enumerate(texts):
            text[i, :len(t)] = torch.tensor(t)
            text_attn[i, :len(t)] = True
        system = torch.tensor(self.system).expand(b, -1)
        input_ids = torch.cat([system, vision_ids, text], 1).to(device)
        attention = torch.cat([torch.ones_like(system, dtype=torch.bool).to(device), vision_attn,
                               text_attn.to(device)], 1)
        kinds = torch.zeros_like(input_ids, dtype=torch.int)
        kinds[input_ids == self.ids.image] = 1
        kinds[input_ids == self.ids.video] = 2
        # rows ordered sample by sample, image by image, as the processor batches them
        image_grid = torch.tensor(img_grids, device=device).repeat(b, 1)
        video_grid = torch.tensor(vid_grids, device=device).repeat(b, 1) if vid_grids else None
        args = {"input_ids": input_ids, "attention_mask": attention.long(),
                "pixel_values": torch.cat([p[i] for i in range(b) for p in img_patches]),
                "image_grid_thw": image_grid}
        if vid_patches:
            args |= {"pixel_values_videos": vid_patches[0].flatten(0, 1), "video_grid_thw": video_grid,
                     "second_per_grid_ts": seconds}
        # positions over the full layout: padding only trails each sequence, masked inputs keep theirs
        args["position_ids"], _ = self.rope_index(input_ids, mm_token_type_ids=kinds, image_grid_thw=image_grid,
                                                  video_grid_thw=video_grid, second_per_grid_ts=seconds,
                                                  attention_mask=None)
        return args, attention
