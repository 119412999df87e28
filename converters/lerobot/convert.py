"""`lola-data convert lerobot SRC --out STORE [--name N] [--views map.yaml] [--reencode] [--ray]`.

SRC is one LeRobot dataset folder (meta/info.json at its top) or a folder of them (one or two
levels down, as a hub cache lays out `owner/name`); each becomes the store dataset named by
`--name` (one dataset only) or by its folder. One job per episode, keyed by the source episode
index, so a re-run skips what is sealed or staged, and on Ray the jobs of every dataset run
together. Each camera is packet-copied when its stream allows (lola_data/store/video_copy.py) and
re-encoded otherwise; the report (STORE/.reports/) says which, with the feature and view
mapping, generated names, and every skipped episode with its reason. The mapping is also
kept in the dataset's `lola/source.json`, per-episode notes in `lola/lerobot_episodes.jsonl`.
"""

from __future__ import annotations

import re
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from lola_data.store import video_copy
from converters.lerobot.episode import EpisodeSkip, load_episode
from converters.lerobot import modality as gr00t
from converters.lerobot.features import FeaturePlan, load_view_overrides, plan_features
from converters.lerobot.source import INDEX_KEYS, LeRobotSource, SourceEpisode, SourceError, check_paths, find_datasets
from converters.ray_pool import RunOptions
from converters.report import EpisodeResult, fail_on_skips, write_report
from lola_data.cache import build_store_cache
from lola_data.errors import LolaDataError
from lola_data.store import DatasetSchema, DatasetWriter, FeatureSet, episode_key
from lola_data.store import layout as store_layout
from lola_data.store import sidecar
from lola_data.store.seal import seal
from lola_data.store.staging import scratch_dir

META_FILE = "lerobot_episodes.jsonl"


@dataclass
class LeRobotOptions(RunOptions):
    name: str | None = None
    views: Path | None = None
    reencode: bool = False
    episodes: list[int] | None = None  # source episode indices to take (default: all)
    skip_bad: bool = False  # skipped episodes are listed in the report instead of failing the run


@dataclass
class DatasetPlan:
    root: Path
    name: str
    features: FeaturePlan
    schema: DatasetSchema
    tasks: dict[int, str]
    copy_formats: dict[str, video_copy.StreamFormat]  # canonical key -> the stream every episode must share
    renumber: dict[int, int]  # source task index -> the store's
    video_modes: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    modality: dict | None = None  # GR00T's meta/modality.json in the store's keys, for lola/


def dataset_name(root: Path) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", root.name).strip("._") or "lerobot"


def _first_format(episodes: list[SourceEpisode], key: str) -> video_copy.StreamFormat | None:
    """The stream format of the first readable video of a camera (a broken one is that episode's skip)."""
    for e in episodes:
        if e.videos[key].path.exists():
            try:
                return video_copy.probe(e.videos[key].path)
            except video_copy.VideoDefect:
                continue
    return None


def plan_dataset(root: Path, name: str, opt: LeRobotOptions, episodes: list[SourceEpisode],
                 unrecorded: dict[str, str]) -> DatasetPlan:
    src = LeRobotSource(root)
    fplan = plan_features(src, load_view_overrides(opt.views), unrecorded)
    tasks = src.tasks()
    specs = dict(fplan.features)
    copy_formats, modes = {}, {}
    for key, src_key in fplan.cameras.items():
        if specs[key]["dtype"] != "video":
            modes[key] = "image feature: PNG frames kept (lossless)"
            continue
        fmt = None if opt.reencode else _first_format(episodes, src_key)
        if opt.reencode:
            modes[key] = "re-encoded (--reencode)"
        elif fmt is None:
            modes[key] = "re-encoded (no episode has a readable video)"
        else:
            refusal = fmt.copy_refusal()
            if refusal:
                modes[key] = f"re-encoded ({refusal})"
            else:
                copy_formats[key] = fmt
                modes[key] = f"packet copy ({fmt.codec} {fmt.width}x{fmt.height} {fmt.pix_fmt})"
                specs[key] = {**specs[key], "info": {
                    "video.height": fmt.height, "video.width": fmt.width, "video.codec": fmt.codec,
                    "video.pix_fmt": fmt.pix_fmt, "video.fps": src.fps, "video.channels": 3,
                    "has_audio": False, "is_depth_map": False}}
    ordered = list(dict.fromkeys(tasks[i] for i in sorted(tasks)))
    renumber = {i: ordered.index(tasks[i]) for i in tasks}
    notes = []
    if fplan.task_columns:
        notes.append(f"task columns {', '.join(fplan.task_columns)}: task indices, kept as the store's")
    kept = gr00t.read_modality(root)
    if kept is not None:
        store_key = {s: c for c, s in fplan.source_of.items()} | {k: k for k in INDEX_KEYS}
        kept, left_out = gr00t.for_store(kept, store_key)
        notes += left_out + [f"{gr00t.SOURCE_FILE} kept as lola/{gr00t.KEPT_FILE} (export writes it back)"]
    if sorted(tasks) != list(range(len(tasks))) or len(ordered) != len(tasks):
        notes.append("task indices renumbered 0..n-1 (the source's have gaps or repeat a task text)")
    source = {"converter": "converters.lerobot", "dataset": name, "source_path": str(root),
              "codebase_version": src.version, "source_robot_type": src.info.get("robot_type"),
              "features": {k: s for k, s in fplan.source_of.items()}, "views": fplan.views,
              "dropped": fplan.dropped, "generated_names": fplan.generated_names, "converted": fplan.converted,
              "video": modes,
              "action_encoding": "as in the source LeRobot dataset (its format does not record one)",
              "episode_meta": f"lola/{META_FILE}",
              **({"modality": f"lola/{gr00t.KEPT_FILE}"} if kept is not None else {})}
    schema = DatasetSchema(fps=src.fps, features=FeatureSet.from_dict(specs), robot_type=src.info.get("robot_type"),
                           source=source, tasks=tuple(ordered))
    return DatasetPlan(root, name, fplan, schema, tasks, copy_formats, renumber, modes, notes, kept)


def convert_episode(plan: DatasetPlan, ep: SourceEpisode, writer: DatasetWriter, on_episode=None) -> EpisodeResult:
    key = episode_key(ep.index)
    res = EpisodeResult(key)
    if writer.done(key):
        return res
    with scratch_dir(writer.store, writer.name) as tmp:
        try:
            for src_key, ref in ep.videos.items():
                if src_key in plan.features.cameras.values() and not ref.path.exists():
                    raise EpisodeSkip(f"episode {ep.index}: {src_key}: video {ref.path} is missing")
            for canon, fmt in plan.copy_formats.items():
                got = video_copy.probe(ep.videos[plan.features.source_of[canon]].path)
                if got != fmt:
                    raise EpisodeSkip(f"episode {ep.index}: {plan.features.source_of[canon]}: stream {got.codec} "
                                      f"{got.width}x{got.height} differs from the first episode's, so it cannot "
                                      "join the copied file (convert with --reencode)")
            loaded = load_episode(ep, plan.features, plan.tasks, plan.schema.fps, set(plan.copy_formats), Path(tmp),
                                  renumber=plan.renumber)
        except (EpisodeSkip, video_copy.VideoDefect) as exc:
            res.skipped = str(exc) if isinstance(exc, EpisodeSkip) else f"episode {ep.index}: {exc}"
            return res
        meta = {"source_episode_index": ep.index, "notes": loaded.notes}
        sidecar.stage_meta(writer.store, writer.name, key, meta)  # before the episode itself
        try:
            writer.add_episode(key, loaded.columns, loaded.tasks, segments=loaded.segments)
        except LolaDataError as exc:  # NaN, a wrong shape: named by the writer
            sidecar.discard_meta(writer.store, writer.name, key)
            res.skipped = f"episode {ep.index}: {exc}"
            return res
    res.frames, res.notes = ep.length, loaded.notes
    if on_episode:
        on_episode(res.frames)
    return res


def _episode_task(plan: DatasetPlan, ep: SourceEpisode, store: str) -> tuple[str, EpisodeResult]:
    from converters.ray_pool import maybe_die

    writer = DatasetWriter(Path(store), plan.name, plan.schema, threads=1, auto_seal=False)
    try:
        return plan.name, convert_episode(plan, ep, writer, maybe_die)
    finally:
        writer.close(seal_staged=False)


def _select(episodes: list[SourceEpisode], wanted: list[int] | None, root: Path) -> list[SourceEpisode]:
    if wanted is None:
        return episodes
    have = {e.index: e for e in episodes}
    missing = [i for i in wanted if i not in have]
    if missing:
        raise SourceError(f"{root}: no episode {missing[0]} (it has {len(episodes)})")
    return [have[i] for i in sorted(set(wanted))]


def run_lerobot(src: str | Path, store: str | Path, opt: LeRobotOptions) -> dict:
    src, store = Path(src), Path(store)
    roots = find_datasets(src)
    if opt.name and len(roots) > 1:
        raise SourceError(f"{src}: --name names one dataset, SRC holds {len(roots)}")
    plans, work = [], []
    for root in roots:
        name = opt.name or dataset_name(root)
        if (store / name).resolve() == root.resolve():
            raise SourceError(f"{root}: it would be converted into itself; give another --out or --name")
        source = LeRobotSource(root)
        every = source.episodes()
        unrecorded = check_paths(source, every)
        episodes = _select(every, opt.episodes, root)
        plan = plan_dataset(root, name, opt, episodes, unrecorded)
        plans.append(plan)
        work += [(plan, ep) for ep in episodes]
        print(f"converting {len(episodes)} episodes of {root} ({source.version}) -> {store / plan.name}")
        for key, mode in plan.video_modes.items():
            print(f"  {key}: {mode}")
    results: dict[str, list[EpisodeResult]] = {p.name: [] for p in plans}
    spent: dict[str, float] = {}  # seconds per dataset (on Ray, datasets share the run's time)
    t0 = time.perf_counter()
    with tqdm(total=len(work), desc="lerobot", unit="ep", disable=not opt.progress) as bar:
        if opt.ray:
            from converters.ray_pool import run_on_ray

            run_on_ray(_episode_task, [(p, ep, str(store)) for p, ep in work], address=opt.ray_address,
                       workers=opt.workers, on_result=lambda _a, r: (results[r[0]].append(r[1]), bar.update(1)))
            for p in plans:
                seal(store, p.name, p.schema)  # tasks only stage: one seal per dataset, in key order
        else:
            for p in plans:
                t1 = time.perf_counter()
                with DatasetWriter(store, p.name, p.schema) as writer:
                    for plan, ep in work:
                        if plan is p:
                            results[p.name].append(convert_episode(p, ep, writer))
                            bar.update(1)
                spent[p.name] = time.perf_counter() - t1
    seconds = time.perf_counter() - t0
    report = {"src": str(src), "store": str(store), "ray": opt.ray, "seconds": round(seconds, 3), "datasets": []}
    for p in plans:
        sidecar.merge_meta(store, p.name, META_FILE)
        if p.modality is not None and (store / p.name / store_layout.INFO_PATH).exists():
            gr00t.keep(store, p.name, p.modality)
        res = results[p.name]
        done = [r for r in res if not r.skipped]
        frames = sum(r.frames for r in done)
        took = spent.get(p.name, seconds)
        report["datasets"].append({
            "name": p.name, "source": str(p.root), "codebase_version": p.schema.source["codebase_version"],
            "episodes": sum(1 for r in done if r.frames), "frames": frames,
            "seconds": round(took, 3), "frames_per_second": round(frames / took, 1) if took else None,
            "features": p.features.source_of, "views": p.features.views, "dropped": p.features.dropped,
            "generated_names": p.features.generated_names, "converted": p.features.converted,
            "video": p.video_modes, "notes": p.notes,
            "skipped": [{"key": r.key, "reason": r.skipped} for r in res if r.skipped],
            "episode_notes": {r.key: r.notes for r in done if r.notes}})
        if opt.cache and (store / p.name / store_layout.INFO_PATH).exists():
            build_store_cache(store, [p.name], progress=opt.progress)
    path = write_report(store, "lerobot", report)
    for d in report["datasets"]:
        print(f"{d['name']}: {d['episodes']} episodes, {d['frames']} frames ({d['frames_per_second']} frames/s); "
              f"{len(d['skipped'])} skipped")
        for key, names in d["generated_names"].items():
            print(f"  {key}: no usable names in info.json; named {names}")
        for key, why in d["dropped"].items():
            print(f"  dropped {key}: {why}")
        for key, what in d["converted"].items():
            print(f"  {key}: {what}")
        for note in d["notes"]:
            print(f"  note: {note}")
        for line in _episode_note_lines(d["episode_notes"]):
            print(f"  note: {line}")
        for s in d["skipped"]:
            print(f"  skipped: {s['reason']}")
    print(f"report: {path}")
    for p, d in zip(plans, report["datasets"]):
        fail_on_skips(p.root, d["skipped"], len(results[p.name]), skip_bad=opt.skip_bad, report=path,
                      error=SourceError)
    return report


def _episode_note_lines(notes: dict[str, list[str]], shown: int = 4) -> list[str]:
    """Per-episode notes as lines a user reads: each distinct note once, with its episode count."""
    counts = Counter(n for per in notes.values() for n in per)
    lines = [f"{n} episode(s): {note}" for note, n in counts.most_common(shown)]
    if len(counts) > shown:
        lines.append(f"{len(counts) - shown} more distinct note(s) under episode_notes in the report")
    return lines
