"""`convert lerobot` on a LeRobot v2.1 dataset: frames/s with packet copy vs re-encode.

    .venv/bin/python benchmarks/bench_lerobot_ingest.py [--episodes 50] [--frames 40] [--size 224]
                                                        [--out build/bench-lerobot]

Generates a v2.1 dataset from the real `v2.1_so101-round4` info.json structure (its `global` and
`wrist` cameras plus a third, `top`, all AV1 with LeRobot's encoder defaults, fps 12), then
converts it twice in fresh processes: as is (every camera packet-copied; frames are decoded once
for image stats) and with `--reencode` (decoded and encoded again with the store's AV1 settings).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from lerobot_fixtures import write_lerobot  # noqa: E402


def convert(src: Path, store: Path, *extra: str) -> dict:
    shutil.rmtree(store, ignore_errors=True)
    proc = subprocess.run([sys.executable, "-m", "lola_data.cli", "convert", "lerobot", str(src), "--out", str(store),
                           "--name", "bench", "--no-cache", *extra], capture_output=True, text=True)
    if proc.returncode:
        raise SystemExit(proc.stderr)
    report = json.loads(Path(proc.stdout.split("report: ")[1].split()[0]).read_text())
    d = report["datasets"][0]
    size = sum(p.stat().st_size for p in (store / "bench" / "videos").rglob("*.mp4"))
    return {"episodes": d["episodes"], "frames": d["frames"], "seconds": d["seconds"],
            "video": sorted(set(m.split(" (")[0] for m in d["video"].values())), "mib": size / 2**20}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for flag, default in (("--episodes", 50), ("--frames", 40), ("--size", 224)):
        ap.add_argument(flag, type=int, default=default)
    ap.add_argument("--out", default="build/bench-lerobot")
    args = ap.parse_args()
    out = Path(args.out)
    src = out / "src"
    shutil.rmtree(src, ignore_errors=True)
    t0 = time.perf_counter()
    write_lerobot(src, "v2.1_so101-round4.json", [args.frames] * args.episodes, size=(args.size, args.size),
                  extra_cameras=("observation.images.top",))
    print(f"generated {args.episodes} episodes x {args.frames} frames x 3 cameras at {args.size}x{args.size} "
          f"in {time.perf_counter() - t0:.1f}s")
    rows = [("packet copy", convert(src, out / "copy")),
            ("re-encode (--reencode)", convert(src, out / "reencode", "--reencode"))]
    header = ["mode", "episodes", "frames", "seconds", "frames/s", "camera-frames/s", "video MiB"]
    table = [header, ["---"] * len(header)]
    table += [[name, r["episodes"], r["frames"], f"{r['seconds']:.1f}", f"{r['frames'] / r['seconds']:.0f}",
               f"{3 * r['frames'] / r['seconds']:.0f}", f"{r['mib']:.1f}"] for name, r in rows]
    print("\n".join("| " + " | ".join(map(str, line)) + " |" for line in table))
    print(f"speed-up of packet copy: {rows[1][1]['seconds'] / rows[0][1]['seconds']:.2f}x")


if __name__ == "__main__":
    main()
