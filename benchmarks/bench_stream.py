"""The stream against LeRobot 0.6.1 doing the same work (the figures of docs/benchmarks.md and docs/scale.md).

    LEROBOT_PYTHON=.venv-lerobot/bin/python .venv/bin/python benchmarks/bench_stream.py [--out build/bench]

Writes (once) a synthetic and a realistic benchmark store and converts the shared Bridge sample
(`convert oxe`, ../shared/fixtures), then measures every figure listed in lola_data/stream/bench.py
and writes them to OUT/stream.json. `lola-data bench` runs the same measurements without Bridge.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from shared_fixtures import FIXTURES  # noqa: E402

from converters.oxe.convert import OxeOptions, run_oxe  # noqa: E402
from lola_data.stream.bench import BenchOptions, run_bench  # noqa: E402

BRIDGE = FIXTURES / "rlds" / "bridge_dataset" / "1.0.0"


def _names(text: str) -> tuple[str, ...]:
    return tuple(x for x in text.split(",") if x)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="build/bench")
    ap.add_argument("--samples", type=int, default=1024, help="timed samples per run, both sides")
    ap.add_argument("--worker-samples", type=int, default=2048, help="timed samples per run of the workers comparison")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rss-samples", type=int, default=20_000)
    ap.add_argument("--kinds", default="realistic,synthetic", help="benchmark stores (bench_stores.py)")
    ap.add_argument("--peer-kinds", default="realistic,synthetic", help="targets LeRobot runs on (bridge: its loop runs anyway)")
    ap.add_argument("--peer-cold", default="none,start,every_batch")
    ap.add_argument("--batch-sizes", default="16,32,64,128,256")
    ap.add_argument("--no-bridge", action="store_true")
    ap.add_argument("--no-large-build", action="store_true", help="skip the 480x640 cache-build figure")
    a = ap.parse_args()
    out = Path(a.out)
    bridge = None
    if not a.no_bridge:
        bridge = out / "bridge-store"
        if not (bridge / "bridge_dataset" / "meta" / "info.json").exists():
            run_oxe(BRIDGE, bridge, OxeOptions(progress=False, cache=False))
    run_bench(BenchOptions(out=out, samples=a.samples, worker_samples=a.worker_samples, repeats=a.repeats, rss_samples=a.rss_samples,
                           kinds=_names(a.kinds), peer_kinds=_names(a.peer_kinds), peer_cold=_names(a.peer_cold),
                           batch_sizes=tuple(int(x) for x in a.batch_sizes.split(",")), bridge=bridge, large_build=not a.no_large_build,
                           lerobot_python=os.environ.get("LEROBOT_PYTHON"), report=out / "stream.json"))


if __name__ == "__main__":
    main()
