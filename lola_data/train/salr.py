"""State-Aware Latent Re-representation (SALR) and the ablation's plain head adapter.

Per layer i, given the state query Q_r [B, N_s, H] and the VLM's K_i, V_i [B, N_v, T, H]:
  K* = Q_r[s] ⊙ K_i[j]   and   V* = Q_r[s] ⊙ V_i[j]   for every state head s and KV head j
       -> [B, N_s·N_v, T, H] (feature space N_s x N_v x H per token),
  K* ⊙ M_k, V* ⊙ M_v with learnable masks M_k, M_v ∈ R^{(N_s·N_v) x H},
  compressed by a learned map over the N_s·N_v heads to N_a heads: K^a, V^a [B, N_a, T, H].
"""

from __future__ import annotations

import torch
from torch import nn


class SALR(nn.Module):
    def __init__(self, state_heads: int, vlm_kv_heads: int, action_kv_heads: int, head_dim: int):
        super().__init__()
        n = state_heads * vlm_kv_heads
        self.n_s, self.n_v, self.n_a = state_heads, vlm_kv_heads, action_kv_heads
        self.mask_k = nn.Parameter(torch.ones(n, head_dim))
        self.mask_v = nn.Parameter(torch.ones(n, head_dim))
        self.compress_k = nn.Parameter(torch.randn(action_kv_heads, n) / n)
        self.compress_v = nn.Parameter(torch.randn(action_kv_heads, n) / n)

    def expand(self, q_r: torch.Tensor, k: torch.Tensor, v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """K*, V* after the masks: [B, N_s·N_v, T, H]."""
        b, _, t, h = k.shape
        k_star = (q_r[:, :, None, None, :] * k[:, None]).reshape(b, self.n_s * self.n_v, t, h)
        v_star = (q_r[:, :, None, None, :] * v[:, None]).reshape(b, self.n_s * self.n_v, t, h)
        return k_star * self.mask_k[None, :, None, :], v_star * self.mask_v[None, :, None, :]

    def forward(self, q_r: torch.Tensor, k: torch.Tensor, v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        k_star, v_star = self.expand(q_r, k, v)
        k_a = torch.einsum("bjth,aj->bath", k_star, self.compress_k.to(k_star.dtype))
        v_a = torch.einsum("bjth,aj->bath", v_star, self.compress_v.to(v_star.dtype))
        return k_a, v_a


class HeadAdapter(nn.Module):
    """Without SALR (ablation): an MLP over the head axis maps N_v VLM heads to N_a; no state."""

    def __init__(self, vlm_kv_heads: int, action_kv_heads: int, width: int = 16):
        super().__init__()
        self.k = nn.Sequential(nn.Linear(vlm_kv_heads, width), nn.GELU(), nn.Linear(width, action_kv_heads))
        self.v = nn.Sequential(nn.Linear(vlm_kv_heads, width), nn.GELU(), nn.Linear(width, action_kv_heads))

    def forward(self, _q_r, k: torch.Tensor, v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return (self.k(k.permute(0, 2, 3, 1)).permute(0, 3, 1, 2),
                self.v(v.permute(0, 2, 3, 1)).permute(0, 3, 1, 2))
