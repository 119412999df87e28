"""AgiBot World conversion: frames/s with the source AV1 copied and re-encoded, on Ray with 2
workers, and where the time goes.

    .venv/bin/python benchmarks/bench_agibot.py [--episodes 6] [--frames 60] [--out build/bench-agibot]

Generates a raw release at the real camera size (3 cameras, 480x640 AV1, 30 fps), converts it
in-process with the source streams copied (the default) and re-encoded, and with `--ray
--workers 2` (a fresh process), then times the stages of one process's work on the same
episodes: h5 reads, source video decode, and the store writer (AV1 encode + stats + staging).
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
from converters.agibot.convert import AgibotOptions, run_agibot, schema_for
from converters.agibot.proprio import read_proprio
from converters.agibot.layout import CAMERAS, DEFAULT_CAMERAS, RawRelease
from converters.agibot.raw_writer import EpisodeSpec, write_release
from lola_data.store import DatasetWriter


def summary(report: dict) -> dict:
    return {k: report[k] for k in ("episodes", "frames", "seconds", "frames_per_second", "video_segments")}


def convert_in_process(src: Path, store: Path, copy_video: bool) -> dict:
    shutil.rmtree(store, ignore_errors=True)
    return summary(run_agibot(src, store, AgibotOptions(progress=False, cache=False, copy_video=copy_video)))


def convert(src: Path, store: Path, *extra: str) -> dict:
    shutil.rmtree(store, ignore_errors=True)
    proc = subprocess.run([sys.executable, "-m", "lola_data.cli", "convert", "agibot", str(src), "--out", str(store),
                           "--no-cache", *extra], capture_output=True, text=True)
    if proc.returncode:
        raise SystemExit(proc.stderr)
    report = json.loads(Path(proc.stdout.split("report: ")[1].split()[0]).read_text())
    return summary(report)


def stages(src: Path, store: Path) -> dict:
    release = RawRelease(src)
    refs = [r for t in release.task_ids() for r in release.episodes(t)]
    t_h5 = t_dec = t_write = 0.0
    frames = 0
    shutil.rmtree(store, ignore_errors=True)
    with DatasetWriter(store, "agibot_world", schema_for(release, refs[0], DEFAULT_CAMERAS, copy_video=False)) as w:
        for ref in refs:
            t = time.perf_counter()
            with h5py.File(release.proprio(ref)) as f:
                p = read_proprio(f, "bench", ref.task_id)
            n = len(p.state)
            t_h5 += time.perf_counter() - t
            t = time.perf_counter()
            cols = {f"observation.images.{CAMERAS[c]}": ep_mod._video(release.video(ref, c), n, "bench")
                    for c in DEFAULT_CAMERAS}
            t_dec += time.perf_counter() - t
            t = time.perf_counter()
            w.add_episode(ref.key, {"observation.state": p.state, "action": p.action, vectors.COMMANDED: p.commanded,
                                    **cols}, "bench")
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
    copied, encoded = convert_in_process(src, out / "s1", True), convert_in_process(src, out / "s0", False)
    rows = {"in-process, source AV1 copied": copied, "in-process, re-encoded": encoded,
            "copy speed-up": round(encoded["seconds"] / copied["seconds"], 2),
            "Ray, 2 workers (copied)": convert(src, out / "s2", "--ray", "--ray-cpus", "2"),
            "stages (one process, re-encoded)": stages(src, out / "s3")}
    for k, v in rows.items():
        print(f"{k}: {v}")
    (out / "agibot.json").write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
