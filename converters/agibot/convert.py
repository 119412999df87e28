"""`lola-data convert agibot`: a raw AgiBot World release -> the store's `agibot_world` dataset.

One job per episode, keyed `task-<id>/episode-<id>`, so a re-run skips what is already sealed
or staged and the episode order is (task, episode) whatever ran the jobs. Episodes that
cannot be converted are skipped with their reason in the report (STORE/.reports/); the
per-episode task name, scene text and sub-task segments go to the dataset's
`lola/agibot_episodes.jsonl`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import av
from tqdm import tqdm

from converters.agibot import vectors
from converters.agibot.episode import EpisodeSkip, load_episode
from converters.agibot.layout import CAMERAS, DEFAULT_CAMERAS, FPS, AgibotError, EpisodeRef, RawRelease
from converters.report import EpisodeResult, write_report
from lola_data.cache import build_store_cache
from lola_data.errors import LolaDataError
from lola_data.store import DatasetSchema, DatasetWriter, FeatureSet
from lola_data.store import layout as store_layout
from lola_data.store import sidecar
from lola_data.store.seal import seal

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


def schema_for(release: RawRelease, first: EpisodeRef, cameras: tuple[str, ...]) -> DatasetSchema:
    spec: dict = {"observation.state": {"dtype": "float32", "shape": [len(vectors.STATE_NAMES)],
                                        "names": vectors.STATE_NAMES},
                  "action": {"dtype": "float32", "shape": [len(vectors.ACTION_NAMES)], "names": vectors.ACTION_NAMES}}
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
              "state_order": "arm-major, left then right: joints 1-7, gripper opening (mm), ee xyz, ee quaternion "
                             "xyzw; head yaw/pitch; waist pitch/lift; base xy + quaternion xyzw",
              "action_encoding": "absolute commands in the state's order; gripper as 1 - closedness (1 = open); "
                                 "base as forward velocity and yaw rate",
              "episode_meta": f"lola/{META_FILE}"}
    return DatasetSchema(fps=FPS, features=FeatureSet.from_dict(spec), robot_type="AgiBot_A2D", source=source)


def convert_episode(release: RawRelease, ref: EpisodeRef, writer: DatasetWriter, cameras: tuple[str, ...],
                    on_episode=None) -> EpisodeResult:
    res = EpisodeResult(ref.key)
    if writer.done(ref.key):
        return res
    try:
        loaded = load_episode(release, ref, cameras)
    except EpisodeSkip as exc:
        res.skipped = str(exc)
        return res
    sidecar.stage_meta(writer.store, NAME, ref.key, loaded.meta)  # before the episode itself
    try:
        writer.add_episode(ref.key, loaded.columns, loaded.tasks)
    except LolaDataError as exc:  # e.g. a camera whose size differs from the dataset's
        sidecar.discard_meta(writer.store, NAME, ref.key)
        res.skipped = f"task {ref.task_id} episode {ref.episode_id}: {exc}"
        return res
    res.frames, res.notes = len(loaded.tasks), loaded.notes
    if on_episode:
        on_episode(res.frames)
    return res


def _episode_task(root: str, ref: EpisodeRef, store: str, schema: DatasetSchema, cameras: tuple[str, ...]) -> EpisodeResult:
    from converters.ray_pool import maybe_die

    release = RawRelease(root)
    writer = DatasetWriter(Path(store), NAME, schema, threads=1, auto_seal=False)
    try:
        return convert_episode(release, ref, writer, cameras, maybe_die)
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
    schema = schema_for(release, refs[0], opt.cameras)
    print(f"converting {len(refs)} AgiBot World episodes of {len(tasks)} task(s) -> {store / NAME}"
          f"{' on Ray' if opt.ray else ''}")
    results: list[EpisodeResult] = []
    t0 = time.perf_counter()
    with tqdm(total=len(refs), desc="agibot", unit="ep", disable=not opt.progress) as bar:
        if opt.ray:
            from converters.ray_pool import run_on_ray

            jobs = [(str(release.root), r, str(store), schema, opt.cameras) for r in refs]
            run_on_ray(_episode_task, jobs, address=opt.ray_address, workers=opt.workers,
                       on_result=lambda _a, res: (results.append(res), bar.update(1)))
            seal(store, NAME, schema)  # tasks only stage: one seal, in key order
        else:
            with DatasetWriter(store, NAME, schema) as writer:
                for ref in refs:
                    results.append(convert_episode(release, ref, writer, opt.cameras))
                    bar.update(1)
    sidecar.merge_meta(store, NAME, META_FILE)
    seconds = time.perf_counter() - t0
    done = [r for r in results if not r.skipped]
    frames = sum(r.frames for r in done)
    report = {"src": str(release.root), "store": str(store), "dataset": NAME, "ray": opt.ray,
              "cameras": list(opt.cameras), "seconds": round(seconds, 3), "episodes": sum(1 for r in done if r.frames),
              "frames": frames, "frames_per_second": round(frames / seconds, 1) if seconds else None,
              "skipped": [{"key": r.key, "reason": r.skipped} for r in results if r.skipped],
              "notes": {r.key: r.notes for r in done if r.notes}}
    if opt.cache and (store / NAME / store_layout.INFO_PATH).exists():
        build_store_cache(store, [NAME], progress=opt.progress)
    path = write_report(store, "agibot", report)
    print(f"{report['episodes']} episodes, {frames} frames in {seconds:.1f}s ({report['frames_per_second']} frames/s); "
          f"{len(report['skipped'])} skipped; report: {path}")
    for s in report["skipped"]:
        print(f"  skipped: {s['reason']}")
    return report
