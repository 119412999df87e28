# The paper's configuration (supplementary "Model Architecture Specifications"): a Qwen2.5-VL-7B
# backbone (28 layers, hidden 3584, 28 heads, 4 KV heads, head dim 128), a 28-layer state
# transformer (hidden 1024, 8 heads) and a 28-layer action expert (hidden 1280, 10 heads).
# Optimizer and schedule as the paper: AdamW (0.9, 0.999), weight decay 0.01, cosine decay,
# 5,000 warmup steps, peak LR 2.5e-5, global batch 1280.
model:
  vlm:
    kind: qwen2_5_vl
    layers: 28
    hidden: 3584
    heads: 28
    kv_heads: 4
    head_dim: 128
    intermediate: 18944
    vocab: 152064
    pretrained: Qwen/Qwen2.5-VL-7B-Instruct   # hub id or directory (--vlm); --params/--plan build from the sizes
    history_as: video     # the 25 history frames as one video (--history-as images: 25 images)
    text_tokens: 48       # instruction tokens the memory plan assumes (instructions are never cut)
    vision: {depth: 32, hidden_size: 1280, intermediate_size: 3420, num_heads: 16, out_hidden_size: 3584,
             patch_size: 14, spatial_merge_size: 2, temporal_patch_size: 2, window_size: 112,
             fullatt_block_indexes: [7, 15, 23, 31]}
  state: {layers: 28, hidden: 1024, heads: 8, tokens: 4}     # 8 heads of 128 = the VLM's head dim
  # N_a (SALR's output heads = the expert's KV heads) is not given in the paper: 5 divides the 10 query heads
  action: {layers: 28, hidden: 1280, heads: 10, kv_heads: 5, horizon: 16, dim: 48}
  state_dim: 48
steps: 200000
global_batch: 1280
micro_batch: 8
lr: 2.5e-5
min_lr_ratio: 0.0
warmup: 5000
weight_decay: 0.01
betas: [0.9, 0.999]
grad_clip: 1.0
strategy: fsdp
activation_checkpointing: true
bf16: true
num_workers: 8
log_every: 10
ckpt_every: 1000
