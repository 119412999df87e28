"""Reader random access: columns and decoded video frames at random (episode, frame) positions.

    .venv/bin/python benchmarks/bench_reader.py [--episodes 20] [--length 100] [--reads 2000]

Writes a store with the writer benchmark's frames (3 cameras 224x224 AV1), then times random
single-frame reads. The mixture sampler (issue #4) builds its fast path on top of this reader.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_writer import ours  # noqa: E402

from lola_data.store import DatasetReader  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--length", type=int, default=100)
    ap.add_argument("--reads", type=int, default=2000)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        ours(Path(tmp), a.episodes, a.length)
        r = DatasetReader(Path(tmp) / "ours")
        rng = np.random.default_rng(0)
        picks = [(int(rng.integers(a.episodes)), int(rng.integers(a.length))) for _ in range(a.reads)]
        t = time.perf_counter()
        for e, f in picks:
            r.frames(e, [f], columns=["observation.state", "action"])
        cols = a.reads / (time.perf_counter() - t)
        t = time.perf_counter()
        for e, f in picks[: a.reads // 4]:
            r.video_frames(e, "observation.images.primary", [f])
        video = (a.reads // 4) / (time.perf_counter() - t)
        t = time.perf_counter()
        for e, f in picks[: a.reads // 8]:
            r.video_frames(e, "observation.images.primary", np.arange(max(0, f - 24), f + 1))
        window = (a.reads // 8) / (time.perf_counter() - t)
    print(f"{a.episodes} episodes x {a.length} frames, 224x224 AV1 GOP 2, one process\n")
    print("| random read | per second |")
    print("|---|---|")
    print(f"| state + action of one frame | {cols:.0f} |")
    print(f"| one decoded video frame | {video:.0f} |")
    print(f"| 25 consecutive decoded frames (one history window) | {window:.1f} windows ({window * 25:.0f} frames) |")


if __name__ == "__main__":
    main()
