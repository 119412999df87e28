"""What freshness and integrity checks cost (docs/reliability.md, docs/stream.md).

    .venv/bin/python benchmarks/bench_freshness.py [--files 500 5000] [--samples 400]
        [--out build/freshness] [--json benchmarks/results/freshness.json]

benchmarks/results/freshness.json and freshness-run2.json are two runs of this command with the
defaults (the second with `--json benchmarks/results/freshness-run2.json`).

Five measurements, one process, one core each:
1. digests: GB/s of CRC-32C (what the cache uses) against blake2b, SHA-256 and zlib's CRC-32 on
   the same 256 MiB buffer, and of `freshness.digest` on a warm 256 MiB file;
2. the cheap look at every open: `freshness.verify` (one stat per source file) on dataset folders
   laid out with as many files as a paper-scale store (about 5,000: LeRobot v3.0's 100 MB data
   and 200 MB video files; empty data and video files, since the look reads none of their
   bytes; real-sized metadata files, which it reads), warm and after dropping the page cache;
3. the content decision after a copy: the same folder's files given new times, verified once;
4. per-sample cost of verification on the stream's read path (`SampleCache`): the paper's
   sample (3 current views as 224 JPEG, a 25-frame 112 raw history, state and actions) on the
   realistic benchmark store, with and without CRC checks, the same rows in the same order,
   alternating rounds so the machine's load hits both alike; CPU time (what a loader core pays)
   and wall time, the same clocks on both sides;
5. repair of one damaged episode (`cache build --verify`) against a full build of the same cache,
   and the CRC read of every piece alone (GB/s).

The JSON records the machine's load average before and after (the machine is shared).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import sys
import time
import zlib
from pathlib import Path

import crc32c
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from lola_data.cache import SampleCache, build_cache, checksums, freshness, layout  # noqa: E402
from lola_data.stream.bench_stores import DATASET, BenchStore, write_store  # noqa: E402


ROUNDS = 7


def _rate(fn, data, rounds: int = 3) -> float:
    """GB/s of one core: CPU time, so that other jobs on the shared machine do not count."""
    fn(data[: 1 << 20])
    best = min(_timed(fn, data, clock=time.process_time) for _ in range(rounds))
    return len(data) / best / 1e9


def _timed(fn, *args, clock=time.perf_counter, **kwargs) -> float:
    t0 = clock()
    fn(*args, **kwargs)
    return clock() - t0


def _both(fn, *args, **kwargs) -> dict:
    """Wall and CPU seconds of one call (CPU sums the build's threads)."""
    c0, w0 = time.process_time(), time.perf_counter()
    fn(*args, **kwargs)
    return {"wall_s": round(time.perf_counter() - w0, 3), "cpu_s": round(time.process_time() - c0, 3)}


def digests(out: Path) -> dict:
    data = os.urandom(256 << 20)
    rates = {"crc32c": _rate(crc32c.crc32c, data), "zlib_crc32": _rate(zlib.crc32, data),
             "blake2b": _rate(lambda b: hashlib.blake2b(b).digest(), data),
             "sha256": _rate(lambda b: hashlib.sha256(b).digest(), data)}
    path = out / "digest.bin"
    path.write_bytes(data)
    freshness.digest(path)  # warm
    rates["freshness.digest, warm file"] = len(data) / min(_timed(freshness.digest, path, clock=time.process_time)
                                                           for _ in range(3)) / 1e9
    path.unlink()
    return {k: round(v, 2) for k, v in rates.items()}


def _layout(root: Path, files: int) -> None:
    (root / "meta/episodes/chunk-000").mkdir(parents=True, exist_ok=True)
    (root / "meta/info.json").write_text(json.dumps({"features": {f"k{i}": {"shape": [7]} for i in range(40)}}))
    (root / "meta/stats.json").write_bytes(os.urandom(200_000))  # stats with image quantiles are this large
    (root / "meta/tasks.parquet").write_bytes(os.urandom(50_000))
    for i in range(files):
        kind = i % 10
        if kind == 0:
            p = root / f"data/chunk-{i // 10000:03d}/file-{i:05d}.parquet"
        elif kind == 1:
            p = root / f"meta/episodes/chunk-000/file-{i:05d}.parquet"
        else:
            p = root / f"videos/observation.images.cam{kind % 3}/chunk-{i // 10000:03d}/file-{i:05d}.mp4"
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(b"x" * 64)
    cache = layout.cache_dir(root)
    cache.mkdir(parents=True, exist_ok=True)
    (cache / layout.MANIFEST).write_text(json.dumps({"sources": freshness.identity(root)}))


def _drop_page_cache(root: Path) -> None:
    for p in root.rglob("*"):
        if p.is_file():
            fd = os.open(p, os.O_RDONLY)
            os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
            os.close(fd)


def open_checks(out: Path, counts: list[int]) -> list[dict]:
    rows = []
    for n in counts:
        root = out / f"ds-{n}"
        shutil.rmtree(root, ignore_errors=True)
        _layout(root, n)
        cache = layout.cache_dir(root)
        recorded = json.loads((cache / layout.MANIFEST).read_text())["sources"]
        _drop_page_cache(root)
        cold = _timed(freshness.verify, root, cache, recorded)
        warm = sorted(_timed(freshness.verify, root, cache, recorded) for _ in range(5))[2]
        for p in root.rglob("*"):  # what cp -r does to every source: new times, same bytes
            if p.is_file() and layout.CACHE_DIR not in p.as_posix():
                os.utime(p, ns=(time.time_ns(), time.time_ns()))
        first = _timed(freshness.verify, root, cache, recorded)
        again = _timed(freshness.verify, root, cache, recorded)
        rows.append({"files": len(recorded), "warm_ms": round(warm * 1e3, 1), "cold_ms": round(cold * 1e3, 1),
                     "us_per_file_cold": round(cold / len(recorded) * 1e6, 1),
                     "after_copy_first_open_ms": round(first * 1e3, 1), "after_copy_next_open_ms": round(again * 1e3, 1)})
        print(f"{len(recorded):>6} files: {rows[-1]}", flush=True)
    return rows


def _sample_reads(cache: SampleCache, rows: np.ndarray, eps: np.ndarray, *, bufs: dict) -> None:
    for row, e in zip(rows.tolist(), eps.tolist()):
        first = int(cache.episodes[e, 0])
        for cam in cache.cameras:
            cache.frames(cam, 224, np.array([row]), bufs["image"])
        hist = np.maximum(np.arange(row - 24, row + 1), first)
        cache.frames(cache.cameras[0], 112, hist, bufs["history"])
        cache.verify_episode(e)
        bufs["state"] = np.array(cache.state[row])
        bufs["action"] = np.array(cache.action[row:row + 8])


def per_sample(root: Path, samples: int) -> dict:
    on, off = SampleCache(root), SampleCache(root, verify=False)
    rng = np.random.default_rng(0)
    ends = on.episodes[:, 0] + on.episodes[:, 1]
    rows = rng.integers(0, int(ends[-1]), samples)
    eps = np.searchsorted(ends, rows, side="right")
    bufs = {"image": np.empty((1, 3, 224, 224), np.uint8), "history": np.empty((25, 3, 112, 112), np.uint8)}
    _sample_reads(on, rows, eps, bufs=bufs)  # warm the page cache: both sides read from memory
    cpu: dict[str, list[float]] = {"verified": [], "unverified": []}
    wall: dict[str, list[float]] = {"verified": [], "unverified": []}
    for _ in range(ROUNDS):
        for name, cache in (("unverified", off), ("verified", on)):
            cache._verified.clear()  # each round pays its episodes' numeric check again
            c0, w0 = time.process_time(), time.perf_counter()
            _sample_reads(cache, rows, eps, bufs=bufs)
            cpu[name].append((time.process_time() - c0) / samples)
            wall[name].append((time.perf_counter() - w0) / samples)
    jpeg = float(np.diff(np.load(layout.jpeg_paths(on.dir, on.cameras[0], 224)[1])).mean())
    out = {"samples": samples, "jpeg_bytes_per_frame": round(jpeg),
           "statistic": f"median of {ROUNDS} alternating rounds, page cache warm"}
    for clock, times in (("cpu", cpu), ("wall", wall)):
        med = {k: sorted(v)[ROUNDS // 2] for k, v in times.items()}
        out[clock] = {"verified_us_per_sample": round(med["verified"] * 1e6, 1),
                      "unverified_us_per_sample": round(med["unverified"] * 1e6, 1),
                      "verification_us_per_sample": round((med["verified"] - med["unverified"]) * 1e6, 1),
                      "overhead_fraction": round(med["verified"] / med["unverified"] - 1, 4),
                      "rounds_us_per_sample": {k: [round(t * 1e6, 1) for t in v] for k, v in times.items()}}
    return out


def repair_vs_build(root: Path) -> dict:
    full = _both(build_cache, root, None, progress=False, force=True)
    cache = layout.cache_dir(root)
    raw = layout.raw_path(cache, SampleCache(root).cameras[0], 112)
    offset = np.load(raw, mmap_mode="r").offset
    episodes = np.load(cache / "episodes.npy")
    with open(raw, "r+b") as fh:  # 16 inverted bytes in one frame of the middle episode
        fh.seek(offset + int(episodes[len(episodes) // 2, 0]) * 3 * 112 * 112 + 777)
        data = fh.read(16)
        fh.seek(-16, os.SEEK_CUR)
        fh.write(bytes(b ^ 0xFF for b in data))
    repaired: list = []
    repair = _both(lambda: repaired.extend(build_cache(root, progress=False, verify=True).get("repaired", [])))
    assert repaired == [len(episodes) // 2], repaired
    verify_only = _both(build_cache, root, None, progress=False, verify=True)
    manifest = json.loads((cache / layout.MANIFEST).read_text())
    crc_cpu = min(_timed(checksums.bad_pieces, cache, manifest, clock=time.process_time) for _ in range(3))
    size = sum(manifest["bytes"].values())
    return {"episodes": len(episodes), "frames": int(manifest["frames"]), "cache_bytes": size,
            "full_build": full, "repair_one_episode": repair,
            "repair_over_build_cpu": round(repair["cpu_s"] / full["cpu_s"], 4),
            "repair_over_build_wall": round(repair["wall_s"] / full["wall_s"], 4),
            "cache_build_verify_nothing_damaged": verify_only,
            "every_piece_crc_cpu_s": round(crc_cpu, 3), "every_piece_crc_gb_per_cpu_s": round(size / crc_cpu / 1e9, 2)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--files", type=int, nargs="+", default=[500, 5000])
    ap.add_argument("--samples", type=int, default=400)
    ap.add_argument("--episodes", type=int, default=12)
    ap.add_argument("--out", default="build/freshness")
    ap.add_argument("--json", default="benchmarks/results/freshness.json")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result = {"command": " ".join(["benchmarks/bench_freshness.py"] + sys.argv[1:]),
              "machine": {"cpus": os.cpu_count(), "load_average_at_start": list(os.getloadavg())}}
    result["digest_gb_per_s"] = digests(out)
    print("digests, GB/s:", result["digest_gb_per_s"], flush=True)
    result["open_check"] = open_checks(out, args.files)
    store = write_store(BenchStore("realistic", args.episodes, 30), out)
    root = store / DATASET
    if not (layout.cache_dir(root) / layout.MANIFEST).exists():
        build_cache(root, progress=False)
    result["per_sample"] = per_sample(root, args.samples)
    print("per sample:", result["per_sample"], flush=True)
    result["repair"] = repair_vs_build(root)
    print("repair:", result["repair"], flush=True)
    result["machine"]["load_average_at_end"] = list(os.getloadavg())
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
