"""Writer throughput: lola-data's store writer against LeRobot 0.6.1's own, same frames, one run.

    LEROBOT_PYTHON=.venv-lerobot/bin/python python benchmarks/bench_writer.py [--episodes 50] [--length 100]

Both write 3 cameras at 224x224 (AV1, LeRobot's default encoder settings), 8-d state and
7-d action, `episodes` x `length` frames at 10 fps. Only writer calls are timed (frames are
generated outside the clock, identically on both sides). Prints a markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))
from frames import CAMERAS, episode_frames, episode_vectors  # noqa: E402

from lola_data.store import DatasetSchema, DatasetWriter, FeatureSet, episode_key, validate_dataset  # noqa: E402


def ours(out: Path, episodes: int, length: int) -> dict:
    features = {"observation.state": {"dtype": "float32", "shape": [8], "names": None},
                "action": {"dtype": "float32", "shape": [7], "names": None}}
    features.update({f"observation.images.{c}": {"dtype": "video", "shape": [224, 224, 3]} for c in CAMERAS})
    schema = DatasetSchema(fps=10, features=FeatureSet.from_dict(features), robot_type="bench")
    spent = 0.0
    t = time.perf_counter()
    writer = DatasetWriter(out, "ours", schema)
    spent += time.perf_counter() - t
    for e in range(episodes):
        imgs = episode_frames(e, length)
        state, action = episode_vectors(e, length)
        cols = {"observation.state": state, "action": action}
        cols.update({f"observation.images.{c}": imgs[c] for c in CAMERAS})
        t = time.perf_counter()
        writer.add_episode(episode_key(e), cols, f"task {e % 4}")
        spent += time.perf_counter() - t
    t = time.perf_counter()
    writer.close()
    spent += time.perf_counter() - t
    validate_dataset(out / "ours")
    size = sum(p.stat().st_size for p in (out / "ours").rglob("*") if p.is_file())
    return {"frames": episodes * length, "seconds": spent, "bytes": size}


def theirs(out: Path, episodes: int, length: int, streaming: bool) -> dict:
    python = os.environ.get("LEROBOT_PYTHON", ".venv-lerobot/bin/python")
    args = [python, str(HERE / "lerobot_writer.py"), str(out), str(episodes), str(length)] + (["streaming"] if streaming else [])
    proc = subprocess.run(args, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        sys.exit(f"LeRobot writer failed: {proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--length", type=int, default=100)
    ap.add_argument("--skip-streaming", action="store_true", help="skip LeRobot's streaming_encoding=True run")
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        rows.append(("lola-data DatasetWriter", ours(tmp / "a", a.episodes, a.length)))
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        rows.append(("LeRobot 0.6.1 (defaults)", theirs(tmp / "b", a.episodes, a.length, False)))
        if not a.skip_streaming:
            rows.append(("LeRobot 0.6.1 (streaming_encoding=True)", theirs(tmp / "c", a.episodes, a.length, True)))
    base = rows[1][1]["frames"] / rows[1][1]["seconds"]
    print(f"{a.episodes} episodes x {a.length} frames, 3 cameras 224x224 AV1, {os.cpu_count()} cores; "
          f"our peak RSS {rss:.0f} MiB\n")
    print("| writer | frames | seconds | frames/s | camera-frames/s | MiB on disk | vs LeRobot defaults |")
    print("|---|---|---|---|---|---|---|")
    for name, r in rows:
        fps = r["frames"] / r["seconds"]
        print(f"| {name} | {r['frames']} | {r['seconds']:.1f} | {fps:.1f} | {fps * 3:.0f} | "
              f"{r['bytes'] / 2**20:.1f} | {fps / base:.2f}x |")


if __name__ == "__main__":
    main()
