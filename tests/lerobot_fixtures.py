"""LeRobot datasets of every layout version, generated from the real info.json structures in
tests/data/lerobot_info/ (same keys, dtypes, names, fps and layout; frames scaled down).

Files are written as LeRobot writes them: parquet through pyarrow with HF `Image` structs of PNG
bytes, mp4 through PyAV (AV1, g=2, LeRobot's encoder defaults; or h264 with B-frames), v2.x with
one file per episode and jsonl metadata, v3.0 with concatenated files and parquet metadata.
`defects` plants the problems the converter must report: {"gap": e, "backwards": e,
"missing_video": e, "corrupt_video": e, "short_video": e, "nan": e, "boundary": e (v3.0)}.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import av
import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lola_data.store import VideoEncoding
from lola_data.store import metadata as md
from lola_data.store import stats as st
from lola_data.store.video import concat_segments, encode_segment

INFO_DIR = Path(__file__).parent / "data" / "lerobot_info"
INDEX = ("timestamp", "frame_index", "episode_index", "index", "task_index")
TASKS = ["pick up the red block", "put it in the bowl", "open the drawer"]


def info_structure(name: str) -> dict:
    return json.loads((INFO_DIR / name).read_text())


def _hwc(spec: dict, size: tuple[int, int]) -> tuple[list[int], bool]:
    chw = str((spec.get("names") or ["x"])[0]).startswith("channel")
    return ([3, *size] if chw else [*size, 3]), chw


def frames_for(key: str, episode: int, length: int, size: tuple[int, int]) -> np.ndarray:
    """Smooth moving colours (lossy video stays close), distinct per camera and episode."""
    h, w = size
    yy, xx = np.mgrid[0:h, 0:w]
    salt = sum(map(ord, key)) % 7
    out = np.empty((length, h, w, 3), np.uint8)
    for t in range(length):
        out[t, ..., 0] = 128 + 100 * np.sin(xx / 7.0 + t * 0.3 + episode + salt)
        out[t, ..., 1] = 128 + 100 * np.cos(yy / 9.0 - t * 0.2 + salt)
        out[t, ..., 2] = (episode * 40 + t * 9 + salt * 30) % 256
    return out


def vector_for(key: str, episode: int, length: int, dim: int, dtype: str) -> np.ndarray:
    rng = np.random.default_rng([sum(map(ord, key)), episode])
    return rng.normal(size=(length, dim)).astype(dtype)


def _encode_bframes(frames: np.ndarray, path: Path, fps: int) -> None:
    with av.open(str(path), "w") as out:
        s = out.add_stream("libx264", rate=fps, options={"bf": "3", "g": "12", "crf": "18"})
        s.pix_fmt, s.width, s.height = "yuv420p", frames.shape[2], frames.shape[1]
        for img in frames:
            out.mux(s.encode(av.VideoFrame.from_ndarray(img, format="rgb24")))
        out.mux(s.encode())


def _png(img: np.ndarray) -> bytes:
    return cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))[1].tobytes()


def _hf_type(spec: dict) -> dict:
    if spec["dtype"] == "image":
        return {"_type": "Image"}
    if spec["shape"] == [1]:
        return {"dtype": spec["dtype"], "_type": "Value"}
    return {"feature": {"dtype": spec["dtype"], "_type": "Value"}, "length": spec["shape"][0], "_type": "Sequence"}


def write_lerobot(root: Path, structure: str, lengths: list[int], *, size: tuple[int, int] = (24, 32),
                  bframes: bool = False, defects: dict | None = None, extra_cameras: tuple[str, ...] = ()) -> dict:
    """Write a dataset; returns {"info", "episodes": [{key: values [T, ...]}], "tasks": [[per frame]]}.

    `extra_cameras`: more cameras like the structure's first visual one (same dtype and info)."""
    info = info_structure(structure)
    first_cam = next(v for v in info["features"].values() if v["dtype"] in ("image", "video"))
    for key in extra_cameras:
        info["features"][key] = json.loads(json.dumps(first_cam))
    version, fps = info["codebase_version"], int(info["fps"])
    defects = defects or {}
    feats = info["features"]
    for spec in feats.values():
        if spec["dtype"] in ("image", "video"):
            spec["shape"], _ = _hwc(spec, size)
            if "info" in spec:
                spec["info"].update({"video.height": size[0], "video.width": size[1]})
    user = {k: v for k, v in feats.items() if k not in INDEX}
    video_keys = [k for k, v in user.items() if v["dtype"] == "video"]
    episodes, frame_tasks, tables, segments = [], [], [], {k: [] for k in video_keys}
    first = 0
    tmp = root / ".gen"
    tmp.mkdir(parents=True, exist_ok=True)
    for e, n in enumerate(lengths):
        values: dict[str, np.ndarray] = {}
        cols, fields = [], []
        for key, spec in user.items():
            if spec["dtype"] in ("image", "video"):
                values[key] = frames_for(key, e, n, size)
                if spec["dtype"] == "video":
                    seg = tmp / f"{key}-{e}.mp4"
                    short = 2 if defects.get("short_video") == e else 0  # the camera stopped two frames early
                    (_encode_bframes if bframes else lambda f, p, r: encode_segment(f, p, r, VideoEncoding()))(
                        values[key][:n - short], seg, fps)
                    segments[key].append(seg)
                    continue
                typ = pa.struct([("bytes", pa.binary()), ("path", pa.string())])
                arr = pa.array([{"bytes": _png(im), "path": f"frame_{i:06d}.png"} for i, im in enumerate(values[key])],
                               typ)
            else:
                values[key] = vector_for(key, e, n, spec["shape"][0], spec["dtype"])
                if defects.get("nan") == e and key in ("observation.state", "state"):
                    values[key][n // 2, 0] = np.nan
                if spec["shape"] == [1]:
                    arr = pa.array(values[key][:, 0])
                else:
                    arr = pa.FixedSizeListArray.from_arrays(pa.array(values[key].reshape(-1)), spec["shape"][0])
            cols.append(arr)
            fields.append(pa.field(key, arr.type))
        tasks = [TASKS[e % 2]] * (n // 2) + [TASKS[2]] * (n - n // 2)
        frame_index = np.arange(n)
        ts = (frame_index / fps).astype(np.float32)
        if defects.get("gap") == e:
            frame_index, ts = frame_index.copy(), ts.copy()
            ts[n // 2:] += 2.0 / fps  # two frames lost in the middle
        if defects.get("backwards") == e:
            ts = ts.copy()
            ts[n // 2] = ts[n // 2 - 2]
        extra = [pa.array(ts, pa.float32()), pa.array(frame_index, pa.int64()), pa.array(np.full(n, e), pa.int64()),
                 pa.array(np.arange(first, first + n), pa.int64()),
                 pa.array([TASKS.index(t) for t in tasks], pa.int64())]
        hf = {"info": {"features": {**{k: _hf_type(user[k]) for k in user if user[k]["dtype"] != "video"},
                                    **{k: _hf_type(feats[k]) for k in INDEX}}}}
        schema = pa.schema(fields + [pa.field(k, a.type) for k, a in zip(INDEX, extra)],
                           metadata={"huggingface": json.dumps(hf)})
        tables.append(pa.Table.from_arrays(cols + extra, schema=schema))
        episodes.append(values)
        frame_tasks.append(tasks)
        first += n
    (root / "meta").mkdir(parents=True, exist_ok=True)
    info.update(total_episodes=len(lengths), total_frames=first, total_tasks=len(TASKS),
                splits={"train": f"0:{len(lengths)}"})
    ep_rows = [{"episode_index": e, "tasks": list(dict.fromkeys(t)), "length": n}
               for e, (n, t) in enumerate(zip(lengths, frame_tasks))]
    if version == "v3.0":
        _write_v3(root, info, tables, segments, ep_rows, fps, defects)
    else:
        _write_v2(root, info, tables, segments, ep_rows, episodes, user, version)
    if version != "v3.0" and video_keys:
        first_video = lambda e: root / info["video_path"].format(episode_chunk=0, video_key=video_keys[0], episode_index=e)
        if "missing_video" in defects:
            first_video(defects["missing_video"]).unlink()
        if "corrupt_video" in defects:
            first_video(defects["corrupt_video"]).write_bytes(b"\x00\x00\x00\x18ftypmp42" + bytes(range(256)) * 4)
    shutil.rmtree(tmp)
    (root / "meta" / "info.json").write_text(json.dumps(info, indent=4))
    return {"info": info, "episodes": episodes, "tasks": frame_tasks}


def _stats(values: dict, user: dict) -> dict:
    out = {}
    for key, v in values.items():
        s = st.image_stats(v) if user[key]["dtype"] in ("image", "video") else st.vector_stats(v)
        out[key] = {k: np.asarray(s[k]).tolist() for k in ("min", "max", "mean", "std", "count")}
    return out


def _write_v2(root: Path, info: dict, tables, segments, ep_rows, episodes, user, version) -> None:
    info["total_videos"] = len(segments) * len(ep_rows)
    for e, table in enumerate(tables):
        path = root / info["data_path"].format(episode_chunk=0, episode_index=e)
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, path)
        for key, segs in segments.items():
            dst = root / info["video_path"].format(episode_chunk=0, video_key=key, episode_index=e)
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(segs[e], dst)
    meta = root / "meta"
    (meta / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in ep_rows))
    (meta / "tasks.jsonl").write_text("".join(json.dumps({"task_index": i, "task": t}) + "\n"
                                              for i, t in enumerate(TASKS)))
    per_ep = [_stats(v, user) for v in episodes]
    if version == "v2.1":
        (meta / "episodes_stats.jsonl").write_text("".join(json.dumps({"episode_index": e, "stats": s}) + "\n"
                                                           for e, s in enumerate(per_ep)))
    else:
        (meta / "stats.json").write_text(json.dumps(per_ep[0]))


def _write_v3(root: Path, info: dict, tables, segments, ep_rows, fps, defects: dict) -> None:
    data = root / info["data_path"].format(chunk_index=0, file_index=0)
    data.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.concat_tables(tables), data)
    lengths = [r["length"] for r in ep_rows]
    for key, segs in segments.items():
        out = root / info["video_path"].format(video_key=key, chunk_index=0, file_index=0)
        out.parent.mkdir(parents=True, exist_ok=True)
        concat_segments(segs, lengths, out, fps)
    starts = np.concatenate([[0], np.cumsum(lengths)])
    rows = []
    for e, r in enumerate(ep_rows):
        shift = 1 if defects.get("boundary") == e else 0  # a scrambled episodes table
        row = {**r, "data/chunk_index": 0, "data/file_index": 0, "dataset_from_index": int(starts[e]) + shift,
               "dataset_to_index": int(starts[e + 1])}
        for key in segments:
            row.update({f"videos/{key}/chunk_index": 0, f"videos/{key}/file_index": 0,
                        f"videos/{key}/from_timestamp": starts[e] / fps, f"videos/{key}/to_timestamp": starts[e + 1] / fps})
        row.update({"meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0})
        rows.append(row)
    path = root / "meta" / "episodes" / "chunk-000" / "file-000.parquet"
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_pylist(rows), path)
    md.write_tasks(root / "meta" / "tasks.parquet", TASKS)
    (root / "meta" / "stats.json").write_text("{}")
