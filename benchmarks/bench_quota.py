"""Quota exactness of the paper's mixture (docs/stream.md): running and per-batch deviation.

    .venv/bin/python benchmarks/bench_quota.py [--samples 100000]

For mixtures/pretrain.yaml (27 datasets, 14.4% down to 0.05%) and global batches 1280, 256
and 100: the largest |running count - target| of any dataset at any batch boundary, the largest
deviation of one batch from its ideal share, and the schedule's cost per global batch.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from lola_data.mixture.quota import Quota
from lola_data.mixture.spec import load_spec

PRETRAIN = Path(__file__).parents[1] / "mixtures" / "pretrain.yaml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100_000)
    a = ap.parse_args()
    weights = [d.weight for d in load_spec(PRETRAIN).datasets]
    print("| global batch | batches | max running deviation | max per-batch deviation | period (steps) | us per batch |")
    print("|---|---|---|---|---|---|")
    for batch in (1280, 256, 100):
        q = Quota(weights, batch)
        steps = -(-a.samples // batch)
        counts = np.zeros(len(weights))
        running = per_batch = 0.0
        t = time.perf_counter()
        for s in range(steps):
            n = q.step_counts(s)
            counts += n
            running = max(running, float(np.abs(counts - q.target(s + 1)).max()))
            per_batch = max(per_batch, float(np.abs(n - q.target(1)).max()))
        us = (time.perf_counter() - t) / steps * 1e6
        print(f"| {batch} | {steps} | {running:.2f} | {per_batch:.2f} | {q.period} | {us:.0f} |")


if __name__ == "__main__":
    main()
