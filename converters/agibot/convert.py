"""`lola-data convert agibot`: a raw AgiBot World release -> the store's `agibot_world` dataset.

One job per episode, keyed `task-<id>/episode-<id>`, so a re-run skips what is already sealed
or staged and the episode order is (task, episode) whatever ran the jobs. Episodes that
cannot be converted are skipped with their reason in the report (STORE/.reports/); the
per-episode task name, scene text and sub-task segments go to the dataset's
`lola/agibot_episodes.jsonl`. A run that skips every episode fails; one that skips some fails
too unless `skip_bad` accepts the skips (the converted episodes stay in the store either way).
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import av
from tqdm import tqdm

from converters.agibot import vectors
from converters.agibot.episode import EpisodeSkip, load_episode
from converters.agibot.layout import CAMERAS, DEFAULT_CAMERAS, FPS, AgibotError, EpisodeRef, RawRelease
from converters.report import EpisodeResult, fail_on_skips, write_report
from lola_data.cache import build_store_cache
from lola_data.errors import LolaDataError
from lola_data.store import DatasetSchema, DatasetWriter, FeatureSet
from lola_data.store import layout as store_layout
from lola_data.store import sidecar
from lola_data.store.seal import seal
from lola_data.store.video import copy_refusal

NAME = "agibot_world"
META_FILE = "agibot_episodes.jsonl"  # in the dataset's lola/ sidecar


@dataclass
class AgibotOptions:
    tasks: list[int] | None = None
    cameras: tuple[str, ...] = DEFAULT_CAMERAS
    ray: bool = False
    ray_address: str | None = None
    workers: int = 2
    progress: bool = True
    cache: bool = True
    skip_bad: bool = False  # skipped episodes are listed in the report instead of failing the run
    copy_video: bool = True  # copy source streams the store can take as they are; re-encode the others


@dataclass
class AgibotResult(EpisodeResult):
    layout: str | None = None  # the proprio layout read (vectors.GRIPPERS)
    uncommanded: dict[str, int] = field(default_factory=dict)
    copied: list[str] = field(default_factory=list)  # cameras whose source stream was copied, not re-encoded
    timestamp_hz: float | None = None  # the rate the source's /timestamp implies (time is frame_index / 30)


def schema_for(release: RawRelease, first: EpisodeRef, cameras: tuple[str, ...],
               copy_video: bool = True) -> DatasetSchema:
    spec: dict = {"observation.state": {"dtype": "float32", "shape": [len(vectors.STATE_NAMES)],
                                        "names": vectors.STATE_NAMES},
                  "action": {"dtype": "float32", "shape": [len(vectors.ACTION_NAMES)], "names": vectors.ACTION_NAMES},
                  vectors.COMMANDED: {"dtype": "bool", "shape": [len(vectors.ACTION_NAMES)],
                                      "names": vectors.ACTION_NAMES}}
    for cam in cameras:
        path = release.video(first, cam)
        try:
            with av.open(str(path)) as c:
                s = c.streams.video[0]
                shape = [s.height, s.width, 3]
        except (av.FFmpegError, OSError) as exc:
            raise AgibotError(f"{path}: cannot read the first episode's {cam} video to size the dataset ({exc})") from exc
        spec[f"observation.images.{CAMERAS[cam]}"] = {"dtype": "video", "shape": shape}
    source = {"converter": "converters.agibot", "dataset": NAME, "source_path": str(release.root),
              "cameras": {cam: CAMERAS[cam] for cam in cameras}, "fps": FPS,
              "video": ("source streams copied unchanged where the store can take them (codec, pixel format, size, "
                        "one packet per frame in order; retimed to k / fps), the others re-encoded; the conversion "
                        "report lists the copied cameras per episode") if copy_video else "re-encoded",
              "state_order": "arm-major, left then right: joints 1-7, gripper opening (mm), ee xyz, ee quaternion "
                             "xyzw; head yaw/pitch; waist pitch/lift; base xy + quaternion xyzw",
              "action_encoding": "absolute commands in the state's order; gripper as 1 - closedness (1 = open); "
                                 "base as forward velocity and yaw rate",
              "commanded_frames": f"{vectors.COMMANDED}: False where that dimension's control source sent no "
                                  "command on the frame (action/<group>/index); the action there holds the last "
                                  "command, the first one before any",
              "proprio_layouts": {name: sorted({f"state/{k}" for k, _ in arms.values()})
                                  for name, arms in vectors.GRIPPERS.items()},
              "episode_meta": f"lola/{META_FILE}"}
    return DatasetSchema(fps=FPS, features=FeatureSet.from_dict(spec), robot_type="AgiBot_A2D", source=source)


def _copyable(release: RawRelease, ref: EpisodeRef, writer: DatasetWriter, cameras: tuple[str, ...], frames: int,
              notes: list[str]) -> dict[str, Path]:
    """Video key -> source mp4 for the cameras whose stream the store can take unchanged."""
    out = {}
    for cam in cameras:
        key, path = f"observation.images.{CAMERAS[cam]}", release.video(ref, cam)
        h, w = writer.schema.features[key].shape[:2]
        refusal = copy_refusal(path, writer.schema.fps, frames, h, w, writer.schema.video)
        if refusal is None:
            out[key] = path
        else:
            notes.append(f"{cam}: re-encoded, not copied: {refusal}")
    return out


def convert_episode(release: RawRelease, ref: EpisodeRef, writer: DatasetWriter, cameras: tuple[str, ...],
                    on_episode=None, copy_video: bool = True) -> AgibotResult:
    res = AgibotResult(ref.key)
    if writer.done(ref.key):
        return res
    try:
        loaded = load_episode(release, ref, cameras)
    except EpisodeSkip as exc:
        res.skipped = str(exc)
        return res
    n = len(loaded.tasks)
    segments = _copyable(release, ref, writer, cameras, n, loaded.notes) if copy_video else {}
    sidecar.stage_meta(writer.store, NAME, ref.key, loaded.meta)  # before the episode itself
    try:
        writer.add_episode(ref.key, loaded.columns, loaded.tasks, segments=segments)
    except LolaDataError as exc:  # e.g. a camera whose size differs from the dataset's
        sidecar.discard_meta(writer.store, NAME, ref.key)
        res.skipped = f"task {ref.task_id} episode {ref.episode_id}: {exc}"
        return res
    res.frames, res.notes = n, loaded.notes
    res.layout, res.uncommanded, res.timestamp_hz = loaded.layout, loaded.uncommanded, loaded.timestamp_hz
    res.copied = [cam for cam in cameras if f"observation.images.{CAMERAS[cam]}" in segments]
    if on_episode:
        on_episode(res.frames)
    return res


def _episode_task(root: str, ref: EpisodeRef, store: str, schema: DatasetSchema, cameras: tuple[str, ...],
                  copy_video: bool) -> AgibotResult:
    from converters.ray_pool import maybe_die

    release = RawRelease(root)
    writer = DatasetWriter(Path(store), NAME, schema, threads=1, auto_seal=False)
    try:
        return convert_episode(release, ref, writer, cameras, maybe_die, copy_video)
    finally:
        writer.close(seal_staged=False)


def run_agibot(src: str | Path, store: str | Path, opt: AgibotOptions) -> dict:
    release, store = RawRelease(src), Path(store)
    unknown = [c for c in opt.cameras if c not in CAMERAS]
    if unknown:
        raise AgibotError(f"unknown camera(s) {', '.join(unknown)} (known: {', '.join(CAMERAS)})")
    tasks = opt.tasks or release.task_ids()
    refs = [ref for t in tasks for ref in release.episodes(t)]
    if not refs:
        raise AgibotError(f"{release.root}: no episodes in task(s) {', '.join(map(str, tasks))}")
    schema = schema_for(release, refs[0], opt.cameras, opt.copy_video)
    print(f"converting {len(refs)} AgiBot World episodes of {len(tasks)} task(s) -> {store / NAME}"
          f"{' on Ray' if opt.ray else ''}")
    results: list[AgibotResult] = []
    t0 = time.perf_counter()
    with tqdm(total=len(refs), desc="agibot", unit="ep", disable=not opt.progress) as bar:
        if opt.ray:
            from converters.ray_pool import run_on_ray

            jobs = [(str(release.root), r, str(store), schema, opt.cameras, opt.copy_video) for r in refs]
            run_on_ray(_episode_task, jobs, address=opt.ray_address, workers=opt.workers,
                       on_result=lambda _a, res: (results.append(res), bar.update(1)))
            seal(store, NAME, schema)  # tasks only stage: one seal, in key order
        else:
            with DatasetWriter(store, NAME, schema) as writer:
                for ref in refs:
                    results.append(convert_episode(release, ref, writer, opt.cameras, copy_video=opt.copy_video))
                    bar.update(1)
    sidecar.merge_meta(store, NAME, META_FILE)
    seconds = time.perf_counter() - t0
    done = [r for r in results if not r.skipped]
    frames = sum(r.frames for r in done)
    converted = [r for r in done if r.frames]
    report = {"src": str(release.root), "store": str(store), "dataset": NAME, "ray": opt.ray,
              "cameras": list(opt.cameras), "seconds": round(seconds, 3), "episodes": len(converted),
              "frames": frames, "frames_per_second": round(frames / seconds, 1) if seconds else None,
              "layouts": dict(sorted(Counter(r.layout for r in converted).items())),
              "per_episode": {r.key: {"layout": r.layout, "frames": r.frames, "uncommanded_frames": r.uncommanded,
                                      "copied_cameras": r.copied, "timestamp_hz": r.timestamp_hz}
                              for r in converted},
              "video_segments": {"copied": sum(len(r.copied) for r in converted),
                                 "re-encoded": sum(len(opt.cameras) - len(r.copied) for r in converted)},
              "skipped": [{"key": r.key, "reason": r.skipped} for r in results if r.skipped],
              "notes": {r.key: r.notes for r in done if r.notes}}
    if opt.cache and (store / NAME / store_layout.INFO_PATH).exists():
        build_store_cache(store, [NAME], progress=opt.progress)
    path = write_report(store, "agibot", report)
    layouts = ", ".join(f"{k} {v}" for k, v in report["layouts"].items()) or "none"
    print(f"{report['episodes']} episodes ({layouts}), {frames} frames in {seconds:.1f}s "
          f"({report['frames_per_second']} frames/s); video segments: {report['video_segments']['copied']} copied, "
          f"{report['video_segments']['re-encoded']} re-encoded; {len(report['skipped'])} skipped; report: {path}")
    for s in report["skipped"]:
        print(f"  skipped: {s['reason']}")
    fail_on_skips(release.root, report["skipped"], len(refs), skip_bad=opt.skip_bad, report=path, error=AgibotError)
    return report
