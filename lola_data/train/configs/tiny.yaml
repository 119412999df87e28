# CPU-sized LoLA: seconds per step on a laptop. The same architecture as lola-10b, scaled down.
model:
  vlm: {kind: tiny, layers: 2, hidden: 64, heads: 4, kv_heads: 2, head_dim: 16, patch: 32, text_tokens: 32}
  state: {layers: 2, hidden: 64, heads: 4, tokens: 4}
  action: {layers: 2, hidden: 64, heads: 4, kv_heads: 2, horizon: 16, dim: 48}
  state_dim: 48
steps: 60
global_batch: 16
lr: 1.0e-3
warmup: 5
weight_decay: 0.01
grad_clip: 1.0
log_every: 5
ckpt_every: 20
