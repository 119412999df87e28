"""What the doctor's camera statistics add to a cache build: CPU per frame of
`frame_stats.episode_stats` on one episode's rendered frames (docs/benchmarks.md, "Doctor").

    .venv/bin/python benchmarks/bench_frame_stats.py [--repeats 20]

The frames are random pixels of the default history rendition (112 px) in 80-frame episodes, the
timing dataset's length: the sums cost the same whatever the pixels say. CPU time of this process,
the least of `repeats` runs of 10 episodes (the machine is shared; neighbours only add).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).parents[1]
sys.path.insert(0, str(ROOT))
from lola_data.cache.frame_stats import episode_stats  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "frame_stats.json"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=20)
    a = ap.parse_args()
    frames = np.random.default_rng(0).integers(0, 256, (80, 112, 112, 3), np.uint8)
    best = float("inf")
    for _ in range(a.repeats):
        c0 = time.process_time()
        for _ in range(10):
            episode_stats(frames)
        best = min(best, (time.process_time() - c0) / (10 * len(frames)))
    result = {"command": "python benchmarks/bench_frame_stats.py " + " ".join(sys.argv[1:]),
              "rendition": "112 px raw", "episode_frames": len(frames), "repeats": a.repeats,
              "cpu_us_per_frame_per_camera": round(best * 1e6, 3), "load_average": list(os.getloadavg())}
    RESULTS.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
