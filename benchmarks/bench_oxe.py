"""OXE conversion throughput and memory on the real Bridge sample (docs/benchmarks.md).

    .venv/bin/python benchmarks/bench_oxe.py [--out build/bench-oxe]

Converts the 25-episode BridgeData V2 sample (../shared/fixtures) in-process and on a local
Ray cluster with 2 workers, and a 10x copy (the same real records in 10 shards) in-process,
each in a fresh process whose peak RSS is read from the kernel. Video: AV1 at LeRobot's
defaults; the sampling cache is built too (it is part of conversion).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from shared_fixtures import FIXTURES  # noqa: E402

BRIDGE = FIXTURES / "rlds" / "bridge_dataset" / "1.0.0"


def tenfold(out: Path) -> Path:
    """A dataset folder holding the sample's train shard 10 times (real records, real framing)."""
    dst = out / "bridge10x" / "bridge_dataset" / "1.0.0"
    if dst.exists():
        return dst
    dst.mkdir(parents=True)
    info = json.loads((BRIDGE / "dataset_info.json").read_text())
    train = next(s for s in info["splits"] if s["name"] == "train")
    info["splits"] = [{**train, "shardLengths": train["shardLengths"] * 10,
                       "numBytes": str(int(train["numBytes"]) * 10)}]
    (dst / "dataset_info.json").write_text(json.dumps(info, indent=2))
    shutil.copy(BRIDGE / "features.json", dst / "features.json")
    for i in range(10):
        shutil.copy(BRIDGE / "bridge_dataset-train.tfrecord-00000-of-00001",
                    dst / f"bridge_dataset-train.tfrecord-{i:05d}-of-00010")
    return dst


_CHILD = ("import resource, sys\nfrom lola_data.cli import main\nrc = main(sys.argv[1:])\n"
          "print('MAXRSS_KIB', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\nsys.exit(rc)")


def run(src: Path, store: Path, *extra: str) -> dict:
    """One conversion in a fresh process; its own peak RSS (the driver's, under Ray)."""
    shutil.rmtree(store, ignore_errors=True)
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _CHILD, "convert", "oxe", str(src), "--out", str(store), *extra],
                          capture_output=True, text=True)
    seconds = time.perf_counter() - t
    if proc.returncode:
        raise SystemExit(proc.stderr)
    peak = int(proc.stdout.split("MAXRSS_KIB")[1].split()[0])
    report = json.loads(Path(proc.stdout.split("report: ")[1].split()[0]).read_text())
    return {"episodes": report["episodes"], "frames": report["frames"], "convert_seconds": report["seconds"],
            "episodes_per_second": report["episodes_per_second"], "frames_per_second": report["frames_per_second"],
            "wall_seconds_with_startup_and_cache": round(seconds, 2),
            "peak_rss_mib": round(peak / 1024, 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="build/bench-oxe")
    out = Path(ap.parse_args().out)
    out.mkdir(parents=True, exist_ok=True)
    rows = {"in-process, 25 episodes": run(BRIDGE, out / "s1"),
            "Ray, 2 workers, 25 episodes": run(BRIDGE, out / "s1ray", "--ray", "--ray-cpus", "2"),
            "in-process, 250 episodes (10x)": run(tenfold(out), out / "s10"),
            "Ray, 2 workers, 250 episodes (10x)": run(tenfold(out), out / "s10ray", "--ray", "--ray-cpus", "2")}
    for k, v in rows.items():
        print(f"{k}: {v}")
    (out / "oxe.json").write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
