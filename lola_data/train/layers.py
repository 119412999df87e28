"""Transformer pieces shared by the tiny VLM, the state transformer and the action expert."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


def sinusoidal(t: torch.Tensor, dim: int, min_period: float = 4e-3, max_period: float = 4.0) -> torch.Tensor:
    """pi0's sin-cos embedding of the flow time t in [0, 1]: [B] -> [B, dim]."""
    frac = torch.linspace(0, 1, dim // 2, device=t.device, dtype=torch.float32)
    period = min_period * (max_period / min_period) ** frac
    x = t.float()[:, None] * (2 * math.pi / period)[None]
    return torch.cat([torch.sin(x), torch.cos(x)], dim=-1)


class Attention(nn.Module):
    """Grouped-query attention. Self-attention exposes its K, V ([B, N_kv, T, H]); cross-attention
    takes them from outside (the action expert attends to SALR's K^a, V^a)."""

    def __init__(self, hidden: int, heads: int, kv_heads: int, head_dim: int, cross: bool = False):
        super().__init__()
        if heads % kv_heads:
            raise ValueError(f"{heads} query heads do not group over {kv_heads} KV heads")
        self.heads, self.kv_heads, self.head_dim = heads, kv_heads, head_dim
        self.q = nn.Linear(hidden, heads * head_dim, bias=False)
        self.o = nn.Linear(heads * head_dim, hidden, bias=False)
        if not cross:
            self.kv = nn.Linear(hidden, 2 * kv_heads * head_dim, bias=False)

    def project_kv(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        b, t, _ = x.shape
        k, v = self.kv(x).view(b, t, 2, self.kv_heads, self.head_dim).permute(2, 0, 3, 1, 4)
        return k, v

    def forward(self, x: torch.Tensor, k: torch.Tensor, v: torch.Tensor, key_mask: torch.Tensor | None = None):
        b, t, _ = x.shape
        q = self.q(x).view(b, t, self.heads, self.head_dim).transpose(1, 2)
        rep = self.heads // k.shape[1]
        k, v = k.repeat_interleave(rep, dim=1), v.repeat_interleave(rep, dim=1)
        mask = None if key_mask is None else key_mask[:, None, None, :]
        y = F.scaled_dot_product_attention(q, k, v, attn_mask=mask)
        return self.o(y.transpose(1, 2).reshape(b, t, -1))


class Block(nn.Module):
    """Pre-norm block: self-attention, optional cross-attention to given K/V, MLP."""

    def __init__(self, hidden: int, heads: int, kv_heads: int, head_dim: int, cross_kv_heads: int | None = None):
        super().__init__()
        self.n1, self.attn = nn.LayerNorm(hidden), Attention(hidden, heads, kv_heads, head_dim)
        self.cross = None
        if cross_kv_heads is not None:
            self.nc, self.cross = nn.LayerNorm(hidden), Attention(hidden, heads, cross_kv_heads, head_dim, cross=True)
        self.n2 = nn.LayerNorm(hidden)
        self.mlp = nn.Sequential(nn.Linear(hidden, 4 * hidden), nn.GELU(), nn.Linear(4 * hidden, hidden))

    def forward(self, x: torch.Tensor, key_mask: torch.Tensor | None = None,
                cross_kv: tuple[torch.Tensor, torch.Tensor] | None = None,
                cross_mask: torch.Tensor | None = None) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
        h = self.n1(x)
        k, v = self.attn.project_kv(h)
        x = x + self.attn(h, k, v, key_mask)
        if self.cross is not None and cross_kv is not None:
            x = x + self.cross(self.nc(x), *cross_kv, cross_mask)
        return x + self.mlp(self.n2(x)), (k, v)
