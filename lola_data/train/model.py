"""LoLA: a VLM backbone, a state transformer with SALR in every layer, and a flow-matching
action expert that cross-attends, layer by layer, to the state-aware K^a, V^a.

Flow matching follows pi0's convention: t = 1 is noise, t = 0 is data; x_t = t·ε + (1−t)·a,
the target velocity is ε − a, t ~ Beta(1.5, 1) scaled to [0.001, 1]; sampling integrates
from t = 1 to 0 with N Euler steps. The loss is the squared error on the real (masked-in)
action entries, summed and divided by a count the caller gives (so sharded batches add up
to the global mean exactly).
"""

from __future__ import annotations

import torch
from torch import nn

from lola_data.train.config import ModelConfig
from lola_data.train.layers import Block, sinusoidal
from lola_data.train.salr import SALR, HeadAdapter


class StateTransformer(nn.Module):
    """The robot state (with its mask) -> `tokens` tokens -> L self-attention layers; after each,
    a projection of the pooled tokens gives that layer's Q_r [B, N_s, H]."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        s, h = cfg.state, cfg.vlm.head_dim
        if s.hidden % s.heads or s.hidden // s.heads != h:
            raise ValueError(f"state transformer: hidden/heads ({s.hidden}/{s.heads}) must equal the VLM head dim {h}")
        self.tokens, self.hidden, self.heads, self.head_dim = s.tokens, s.hidden, s.heads, h
        self.inp = nn.Linear(2 * cfg.state_dim, s.tokens * s.hidden)
        self.blocks = nn.ModuleList(Block(s.hidden, s.heads, s.heads, h) for _ in range(s.layers))
        self.q_r = nn.ModuleList(nn.Linear(s.hidden, s.heads * h) for _ in range(s.layers))

    def forward(self, state: torch.Tensor, state_mask: torch.Tensor) -> list[torch.Tensor]:
        b = state.shape[0]
        x = self.inp(torch.cat([state * state_mask, state_mask.float()], -1)).view(b, self.tokens, self.hidden)
        out = []
        for block, proj in zip(self.blocks, self.q_r):
            x, _ = block(x)
            out.append(proj(x.mean(1)).view(b, self.heads, self.head_dim))
        return out


class ActionExpert(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        a, h = cfg.action, cfg.vlm.head_dim
        if a.hidden % a.heads or a.hidden // a.heads != h:
            raise ValueError(f"action expert: hidden/heads ({a.hidden}/{a.heads}) must equal the VLM head dim {h}")
        self.inp = nn.Linear(a.dim, a.hidden)
        self.pos = nn.Parameter(torch.randn(a.horizon, a.hidden) * 0.02)
        self.time = nn.Sequential(nn.Linear(a.hidden, a.hidden), nn.SiLU(), nn.Linear(a.hidden, a.hidden))
        self.blocks = nn.ModuleList(Block(a.hidden, a.heads, a.heads, h, cross_kv_heads=a.kv_heads)
                                    for _ in range(a.layers))
        self.out = nn.Sequential(nn.LayerNorm(a.hidden), nn.Linear(a.hidden, a.dim))
        self.hidden = a.hidden

    def forward(self, x_t: torch.Tensor, t: torch.Tensor, kv: list[tuple[torch.Tensor, torch.Tensor]],
                key_mask: torch.Tensor) -> torch.Tensor:
        x = self.inp(x_t) + self.pos[None] + self.time(sinusoidal(t, self.hidden))[:, None]
        for block, layer_kv in zip(self.blocks, kv):
            x, _ = block(x, None, layer_kv, key_mask)
        return self.out(x)


def build_vlm(cfg: ModelConfig, views: int, history: int) -> nn.Module:
    if cfg.vlm.kind == "tiny":
        from lola_data.train.vlm_tiny import TinyVLM

        return TinyVLM(cfg.vlm, views, history)
    if cfg.vlm.kind == "qwen2_5_vl":
        from lola_data.train.vlm_qwen import QwenVLM

        return QwenVLM(cfg.vlm)
    raise ValueError(f"unknown VLM kind {cfg.vlm.kind!r} (tiny or qwen2_5_vl)")


class LoLA(nn.Module):
    def __init__(self, cfg: ModelConfig, views: int = 3, history: int = 25, activation_checkpointing: bool = False):
        super().__init__()
        self.cfg = cfg
        self.vlm = build_vlm(cfg, views, history)
        if cfg.state.layers != self.vlm.num_layers:
            raise ValueError(f"the state transformer needs the VLM's depth ({self.vlm.num_layers}), has {cfg.state.layers}")
        self.state = StateTransformer(cfg)
        n_v, n_a, h = self.vlm.num_kv_heads, cfg.action.kv_heads, cfg.vlm.head_dim
        self.adapters = nn.ModuleList((SALR(cfg.state.heads, n_v, n_a, h) if cfg.salr else HeadAdapter(n_v, n_a))
                                      for _ in range(self.vlm.num_layers))
        self.expert = ActionExpert(cfg)
        # action layer m reads VLM layer m * L // M (one-to-one when M == L)
        self.layer_map = [m * self.vlm.num_layers // cfg.action.layers for m in range(cfg.action.layers)]
        if cfg.freeze_vlm:
            self.vlm.requires_grad_(False)
        if activation_checkpointing:
            from lola_data.train.sharding import checkpoint_units

            checkpoint_units(self)

    def unit_classes(self) -> tuple[type, ...]:
        """The layers that are shard units and activation-checkpointing units."""
        return (Block, *getattr(self.vlm, "unit_classes", ()))

    def encode(self, batch: dict) -> tuple[list[tuple[torch.Tensor, torch.Tensor]], torch.Tensor]:
        """K^a, V^a for each action layer, and the key mask over the VLM's tokens."""
        with torch.set_grad_enabled(torch.is_grad_enabled() and not self.cfg.freeze_vlm):
            kv, key_mask = self.vlm(batch, use_history=self.cfg.history)
        state, state_mask = batch["state"], batch["state_mask"]
        if not self.cfg.use_state:  # Q_r then comes from the learned biases alone
            state, state_mask = torch.zeros_like(state), torch.zeros_like(state_mask)
        q_r = self.state(state, state_mask)
        adapted = [adapter(q, k, v) for adapter, q, (k, v) in zip(self.adapters, q_r, kv)]
        return [adapted[i] for i in self.layer_map], key_mask

    def forward(self, batch: dict, noise: torch.Tensor, t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(sum of squared velocity errors over real action entries, number of those entries).
        The training entry point, so DDP/FSDP wrappers see it."""
        actions, mask = batch["actions"], batch["action_mask"]
        kv, key_mask = self.encode(batch)
        x_t = t[:, None, None] * noise + (1 - t[:, None, None]) * actions
        v = self.expert(x_t, t, kv, key_mask)
        err = ((v - (noise - actions)) ** 2) * mask
        return err.sum(), mask.sum()

    @torch.no_grad()
    def sample(self, batch: dict, noise: torch.Tensor, steps: int = 10) -> torch.Tensor:
        """Actions [B, H, D] by Euler integration from t = 1 (noise) to t = 0."""
        kv, key_mask = self.encode(batch)
        x, dt = noise, -1.0 / steps
        for k in range(steps):
            t = torch.full((x.shape[0],), 1.0 + k * dt, device=x.device)
            x = x + dt * self.expert(x, t, kv, key_mask)
        return x

    def parameter_report(self) -> dict[str, int]:
        parts = {"vlm": self.vlm, "state_transformer": self.state, "salr" if self.cfg.salr else "head_adapter":
                 self.adapters, "action_expert": self.expert}
        report = {k: sum(p.numel() for p in m.parameters()) for k, m in parts.items()}
        report["total"] = sum(report.values())
        return report


def draw_noise(global_index: torch.Tensor, seed: int, step: int, horizon: int, dim: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-sample flow time and noise from (seed, step, global sample index): the same whatever
    the ranks, workers or micro-batches, so a resumed or re-sharded run draws the same numbers
    (the step matters only when one batch is seen repeatedly, as in the overfitting check)."""
    noise, t = [], []
    for i in global_index.tolist():
        g = torch.Generator().manual_seed(hash((seed, step, int(i))) % (2**63))
        u = torch.rand((), generator=g)
        t.append(u ** (1 / 1.5) * 0.999 + 0.001)  # Beta(1.5, 1) by its inverse CDF (F(x) = x^1.5)
        noise.append(torch.randn(horizon, dim, generator=g))
    return torch.stack(noise), torch.stack(t)
