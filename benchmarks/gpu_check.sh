#!/usr/bin/env bash
# The trainer's CUDA paths, which the project's CPU machines never run, in under 10 minutes on one
# GPU: bf16 autocast (plain/DDP path), FSDP2 with its bf16 mixed-precision policy and fp32
# gradient reduction (torchrun, one process), activation checkpointing, both over the tiny
# Qwen2.5-VL checkpoint stored in bf16; then the memory plan's activation estimate against
# CUDA's allocator at the 7B's real widths (benchmarks/gpu_memory.py).
#
#   bash benchmarks/gpu_check.sh            # from the repository root; writes build/gpu-check
#   DRY_RUN_CPU=1 STEPS=3 bash benchmarks/gpu_check.sh   # the same commands on CPU (no CUDA checked)
set -euo pipefail
PY=${PY:-.venv/bin/python}
OUT=${OUT:-build/gpu-check}
STEPS=${STEPS:-20}
DEVICE=cuda
[ "${DRY_RUN_CPU:-0}" = 1 ] && DEVICE=cpu
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"
rm -rf "$OUT" && mkdir -p "$OUT"

echo "== device"
if [ "$DEVICE" = cuda ]; then
  $PY -c "import torch; assert torch.cuda.is_available(), 'no CUDA device'; print(torch.__version__, torch.cuda.get_device_name(0))"
else
  echo "dry run on CPU: the commands run, no CUDA path is exercised"
fi

echo "== tiny Qwen2.5-VL checkpoint (offline) and a small store"
CKPT=$($PY tests/train_qwen_checkpoint.py | tail -1)
$PY - "$OUT" <<'PY'
import sys
sys.path.insert(0, "tests")
from pathlib import Path
from train_helpers import small_store
small_store(Path(sys.argv[1]))
PY
cat > "$OUT/qwen-tiny.yaml" <<YAML
model:
  vlm: {kind: qwen2_5_vl, layers: 2, hidden: 64, heads: 4, kv_heads: 2, head_dim: 16}
  state: {layers: 2, hidden: 64, heads: 4, tokens: 4}
  action: {layers: 2, hidden: 64, heads: 4, kv_heads: 2, horizon: 8, dim: 4}
  state_dim: 6
steps: $STEPS
global_batch: 8
lr: 1.0e-3
warmup: 2
activation_checkpointing: true
bf16: true
log_every: 5
ckpt_every: $(( STEPS / 2 > 0 ? STEPS / 2 : 1 ))
YAML
ARGS=(--config "$OUT/qwen-tiny.yaml" --vlm "$CKPT" --store "$OUT/store" --spec "$OUT/spec.yaml")

echo "== one process: bf16 autocast, activation checkpointing"
$PY -m lola_data.cli train "${ARGS[@]}" --out "$OUT/plain" --strategy ddp
echo "== torchrun, one process: FSDP2 units, bf16 parameters, fp32 reduction"
$PY -m torch.distributed.run --nproc_per_node 1 -m lola_data.cli train "${ARGS[@]}" --out "$OUT/fsdp" --strategy fsdp
$PY - "$OUT" <<'PY'
import json, sys, math
out = sys.argv[1]
a, b = (json.load(open(f"{out}/{r}/train_log.json"))["losses"] for r in ("plain", "fsdp"))
assert all(math.isfinite(x) for x in a + b), "non-finite loss"
gap = max(abs(x - y) / max(abs(x), 1e-6) for x, y in zip(a, b))
print(f"plain {a[0]:.4f} -> {a[-1]:.4f}; fsdp {b[0]:.4f} -> {b[-1]:.4f}; largest relative gap {gap:.3%} (bf16)")
assert gap < 0.05, "FSDP2 and the plain path disagree beyond bf16 noise"
PY
echo "== resume after the run (the FSDP2 run's checkpoint reloads in a plain process, 2 more steps)"
$PY -m lola_data.cli train "${ARGS[@]}" --out "$OUT/fsdp" --strategy ddp --steps $(( STEPS + 2 ))

echo "== memory plan vs CUDA allocator (lola-10b widths, 2 layers each)"
if [ "$DEVICE" = cuda ]; then
  $PY benchmarks/gpu_memory.py --layers 2 --micro 2 4
else
  $PY benchmarks/gpu_memory.py --layers 1 --micro 1 --device cpu
fi
echo "gpu check passed"
