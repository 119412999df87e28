"""AgiBot World conversion: frames/s in-process and on Ray with 2 workers, and where the time goes.

    .venv/bin/python benchmarks/bench_agibot.py [--episodes 6] [--frames 60] [--out build/bench-agibot]

Generates a raw release at the real camera size (3 cameras, 480x640 AV1, 30 fps), converts it
in-process and with `--ray --workers 2` (fresh processes), then times the stages of one
process's work on the same episodes: h5 reads, source video decode, and the store writer
(AV1 encode + stats + staging).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import h5py

from converters.agibot import episode as ep_mod
from converters.agibot import vectors
from converters.agibot.convert import schema_for
from converters.agibot.layout import CAMERAS, DEFAULT_CAMERAS, RawRelease
from converters.agibot.raw_writer import EpisodeSpec, write_release
from lola_data.store import DatasetWriter


def convert(src: Path, store: Path, *extra: str) -> dict:
    shutil.rmtree(store, ignore_errors=True)
    proc = subprocess.run([sys.executable, "-m", "lola_data.cli", "convert", "agibot", str(src), "--out", str(store),
                           "--no-cache", *extra], capture_output=True, text=True)
    if proc.returncode:
        raise SystemExit(proc.stderr)
    report = json.loads(Path(proc.stdout.split("report: ")[1].split()[0]).read_text())
    return {k: report[k] for k in ("episodes", "frames", "seconds", "frames_per_second")}


def stages(src: Path, store: Path) -> dict:
    release = RawRelease(src)
    refs = [r for t in release.task_ids() for r in release.episodes(t)]
    t_h5 = t_dec = t_write = 0.0
    frames = 0
    shutil.rmtree(store, ignore_errors=True)
    with DatasetWriter(store, "agibot_world", schema_for(release, refs[0], DEFAULT_CAMERAS)) as w:
        for ref in refs:
            t = time.perf_counter()
            with h5py.File(release.proprio(ref)) as f:
                n = ep_mod._frames(f, "bench")
                state = ep_mod._vector(f, vectors.STATE, n, "bench", [], action=False)
                action = ep_mod._vector(f, vectors.ACTION, n, "bench", [], action=True)
            t_h5 += time.perf_counter() - t
            t = time.perf_counter()
            cols = {f"observation.images.{CAMERAS[c]}": ep_mod._video(release.video(ref, c), n, "bench")
                    for c in DEFAULT_CAMERAS}
            t_dec += time.perf_counter() - t
            t = time.perf_counter()
            w.add_episode(ref.key, {"observation.state": state, "action": action, **cols}, "bench")
            t_write += time.perf_counter() - t
            frames += n
    total = t_h5 + t_dec + t_write
    return {"frames": frames, "h5_read_s": round(t_h5, 3), "video_decode_s": round(t_dec, 3),
            "writer_encode_stats_stage_s": round(t_write, 3),
            "shares": {k: round(v / total, 3) for k, v in (("h5", t_h5), ("decode", t_dec), ("writer", t_write))}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=6)
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--out", default="build/bench-agibot")
    a = ap.parse_args()
    out = Path(a.out)
    src = out / "raw"
    if not src.exists():
        half = a.episodes // 2
        write_release(src, {327: [EpisodeSpec(e, a.frames) for e in range(half)],
                            390: [EpisodeSpec(e, a.frames) for e in range(half, a.episodes)]}, size=(480, 640))
    rows = {"in-process": convert(src, out / "s1"), "Ray, 2 workers": convert(src, out / "s2", "--ray", "--ray-cpus", "2"),
            "stages (one process)": stages(src, out / "s3")}
    for k, v in rows.items():
        print(f"{k}: {v}")
    (out / "agibot.json").write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
