"""OXE conversion on a Ray cluster of 1 and 2 worker nodes (docs/benchmarks.md).

    .venv/bin/python benchmarks/bench_ray_nodes.py [--out build/bench-ray-nodes]

A head (0 CPUs: it only schedules) and 1 or 2 worker nodes of 1 CPU each, started on this
machine with Ray's own cluster utilities (each node its own raylet and worker processes),
convert the Bridge sample's train shard written 10 times (benchmarks/bench_oxe.py's input,
10 shards, 250 real episodes). Timed: `run_oxe` with the cluster's address, from the first
task to the seal, without the cluster's start-up; no sampling cache.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

from ray.cluster_utils import Cluster

from bench_oxe import tenfold
from converters.oxe.convert import OxeOptions, run_oxe
from lola_data.store import validate_dataset


def convert_on(nodes: int, src: Path, store: Path) -> dict:
    shutil.rmtree(store, ignore_errors=True)
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0})
    try:
        for _ in range(nodes):
            cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        t = time.perf_counter()
        report = run_oxe(src, store, OxeOptions(progress=False, cache=False, ray=True, ray_address=cluster.address))
        seconds = time.perf_counter() - t
    finally:
        cluster.shutdown()
    validate_dataset(store / "bridge_dataset")
    return {"worker_nodes": nodes, "episodes": report["episodes"], "frames": report["frames"],
            "seconds": round(seconds, 2), "frames_per_second": round(report["frames"] / seconds, 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="build/bench-ray-nodes")
    out = Path(ap.parse_args().out)
    src = tenfold(out)
    rows = [convert_on(n, src, out / f"store-{n}") for n in (1, 2)]
    for r in rows:
        print(r)
    print(f"1 -> 2 worker nodes: {rows[0]['seconds'] / rows[1]['seconds']:.2f}x")
    (out / "ray_nodes.json").write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
