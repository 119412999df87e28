"""Stream throughput vs the decode floor and LeRobot 0.6.1 (the figures of docs/benchmarks.md).

    LEROBOT_PYTHON=.venv-lerobot/bin/python .venv/bin/python benchmarks/bench_stream.py [--out build/bench]

The same as `lola-data bench --lerobot-python $LEROBOT_PYTHON --report build/bench/stream.json`.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from lola_data.stream.bench import BenchOptions, run_bench


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="build/bench")
    ap.add_argument("--samples", type=int, default=2048)
    ap.add_argument("--rss-samples", type=int, default=20_000)
    a = ap.parse_args()
    out = Path(a.out)
    run_bench(BenchOptions(out=out, samples=a.samples, rss_samples=a.rss_samples,
                           lerobot_python=os.environ.get("LEROBOT_PYTHON"), report=out / "stream.json"))


if __name__ == "__main__":
    main()
