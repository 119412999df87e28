"""Frame-filter planning cost: the spec's filters over a dataset's cached arrays, as a stream
plan runs them once (never per sample), and the schedule's per-sample cost with kept anchors.

    python benchmarks/bench_filters.py [--episodes 5000] [--length 200]

The arrays are generated (state [F, 15], action [F, 7] with 10% still steps); prints a table.
"""

from __future__ import annotations

import argparse
import time
from fractions import Fraction

import numpy as np

from lola_data.mixture.filters import FrameFilter, apply_filters
from lola_data.mixture.schedule import Schedule


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--episodes", type=int, default=5000)
    p.add_argument("--length", type=int, default=200)
    a = p.parse_args()
    frames = a.episodes * a.length
    rng = np.random.default_rng(0)
    lengths = np.full(a.episodes, a.length, np.int64)
    episodes = np.stack([np.arange(a.episodes) * a.length, lengths], 1)
    state = np.cumsum(rng.normal(0, 0.01, (frames, 15)), 0).astype(np.float32)
    action = rng.normal(0, 0.1, (frames, 7)).astype(np.float32)
    action[rng.random(frames) < 0.1, :6] = 0
    filters = (FrameFilter("idle", threshold=1e-3, window=10, key="state"), FrameFilter("noop", threshold=1e-4))
    t0 = time.perf_counter()
    result = apply_filters(filters, episodes, state, action, "bench", "bench.yaml")
    plan_s = time.perf_counter() - t0
    rows = []
    for kept in (None, result.kept):
        schedule = Schedule([lengths, lengths[:10]], [Fraction(9, 10), Fraction(1, 10)], 1280, 0, [kept, None])
        t0 = time.perf_counter()
        for step in range(50):
            schedule.rows(step)
        rows.append(50 * 1280 / (time.perf_counter() - t0))
    print("| frames | filters | plan seconds | kept | schedule samples/s (no filter) | (filtered) |")
    print("|---|---|---|---|---|---|")
    print(f"| {frames:,} | idle(state, 10) + noop | {plan_s:.2f} | {len(result.kept):,} | {rows[0]:,.0f} | {rows[1]:,.0f} |")


if __name__ == "__main__":
    main()
