"""The stream against LeRobot 0.6.1 doing the same work (the figures of docs/benchmarks.md).

    LEROBOT_PYTHON=.venv-lerobot/bin/python .venv/bin/python benchmarks/bench_stream.py [--out build/bench]
    .venv/bin/python benchmarks/render_docs.py     # docs/benchmarks.md's tables from the report

Writes (once) the realistic benchmark store and converts the shared Bridge sample (`convert
oxe`, ../shared/fixtures), then measures every figure listed in lola_data/stream/bench.py and
bench_compare.py and writes them, with this command line and the machine's load, to
benchmarks/results/stream.json (`--report`). `lola-data bench` runs the same measurements
without Bridge.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from shared_fixtures import FIXTURES  # noqa: E402

from converters.oxe.convert import OxeOptions, run_oxe  # noqa: E402
from lola_data.stream.bench import BenchOptions, run_bench  # noqa: E402

BRIDGE = FIXTURES / "rlds" / "bridge_dataset" / "1.0.0"
REPORT = Path(__file__).parent / "results" / "stream.json"


def _names(text: str) -> tuple[str, ...]:
    return tuple(x for x in text.split(",") if x)


def _per_target(text: str, default: dict) -> dict:
    """'realistic=256,bridge=1024' over the defaults."""
    out = dict(default)
    for item in _names(text):
        name, _, n = item.partition("=")
        out[name] = int(n)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="build/bench")
    ap.add_argument("--report", type=Path, default=REPORT)
    ap.add_argument("--samples", type=int, default=1024, help="timed samples per run of our stream alone")
    ap.add_argument("--worker-samples", type=int, default=2048, help="timed samples per run of the workers comparison")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rss-samples", type=int, default=20_000)
    ap.add_argument("--kinds", default="realistic", help="benchmark stores (bench_stores.py)")
    ap.add_argument("--peer-workers", default="0,2", help="worker counts compared with LeRobot, both sides")
    ap.add_argument("--peer-samples", default="", help="timed samples per LeRobot comparison run, e.g. realistic=256")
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
    peer = os.environ.get("LEROBOT_PYTHON")
    command = shlex.join(["python", "benchmarks/bench_stream.py", *sys.argv[1:]])
    defaults = BenchOptions()
    run_bench(BenchOptions(
        out=out, samples=a.samples, worker_samples=a.worker_samples, repeats=a.repeats, rss_samples=a.rss_samples,
        kinds=_names(a.kinds), peer_workers=tuple(int(x) for x in _names(a.peer_workers)),
        peer_samples=_per_target(a.peer_samples, defaults.peer_samples),
        batch_sizes=tuple(int(x) for x in a.batch_sizes.split(",")), bridge=bridge, large_build=not a.no_large_build,
        lerobot_python=peer, report=a.report, command=f"LEROBOT_PYTHON={peer} {command}" if peer else command))


if __name__ == "__main__":
    main()
