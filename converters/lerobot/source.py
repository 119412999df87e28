"""One LeRobot dataset folder, any of v2.0 / v2.1 / v3.0, as a list of episodes.

v2.x keeps one parquet per episode and one mp4 per episode and camera (timestamps from 0),
with `meta/episodes.jsonl` and `meta/tasks.jsonl`; v3.0 keeps many episodes per file, found
through `meta/episodes/*.parquet` (with each camera's `from_timestamp` within its mp4) and
`meta/tasks.parquet`. Files are always located through the episode list, never by globbing.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import pyarrow.parquet as pq

from lola_data.errors import LolaDataError

VERSIONS = ("v2.0", "v2.1", "v3.0")
INDEX_KEYS = ("timestamp", "frame_index", "episode_index", "index", "task_index")


class SourceError(LolaDataError):
    """A LeRobot source folder is unreadable or not a LeRobot dataset (names the file)."""


@dataclass(frozen=True)
class VideoRef:
    path: Path
    from_timestamp: float  # where the episode starts within the file
    to_timestamp: float | None = None  # v3.0: where it ends (the next episode's frames follow); v2.x: the file's end


@dataclass(frozen=True)
class SourceEpisode:
    index: int
    length: int
    tasks: list[str]
    data_path: Path
    videos: dict[str, VideoRef] = field(default_factory=dict)  # source video key -> file
    from_index: int | None = None  # v3.0: the global `index` of its first row, as LeRobot reads it


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise SourceError(f"{path}: missing") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SourceError(f"{path}: not valid JSON ({exc})") from None


def _read_jsonl(path: Path) -> list[dict]:
    try:
        lines = path.read_text().splitlines()
    except FileNotFoundError:
        raise SourceError(f"{path}: missing") from None
    out = []
    for n, line in enumerate(lines, 1):
        if line.strip():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError as exc:
                raise SourceError(f"{path}:{n}: not valid JSON ({exc})") from None
    return out


class LeRobotSource:
    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.info = _read_json(self.root / "meta" / "info.json")
        self.version = self.info.get("codebase_version")
        if self.version not in VERSIONS:
            raise SourceError(f"{self.root / 'meta/info.json'}: codebase_version {self.version!r} "
                              f"(reads {', '.join(VERSIONS)})")
        fps = self.info.get("fps")  # GR00T writes 20.0: a whole float is that integer
        if isinstance(fps, bool) or not isinstance(fps, (int, float)) or fps <= 0 or float(fps) != int(fps):
            raise SourceError(f"{self.root / 'meta/info.json'}: fps {fps!r} is not a positive whole number "
                              "(LeRobot datasets run at one integer rate)")
        self.fps = int(fps)
        self.features: dict[str, dict] = self.info.get("features") or {}
        if not self.features:
            raise SourceError(f"{self.root / 'meta/info.json'}: no features")
        self.video_keys = [k for k, f in self.features.items() if f.get("dtype") == "video"]
        info = self.root / "meta/info.json"
        if not self.info.get("data_path"):
            raise SourceError(f"{info}: no data_path")
        if self.video_keys and not self.info.get("video_path"):
            raise SourceError(f"{info}: video features ({', '.join(self.video_keys)}) but no video_path")

    @property
    def name(self) -> str:
        return self.root.name

    def tasks(self) -> dict[int, str]:
        """task_index -> task text."""
        try:
            return self._tasks()
        except KeyError as exc:
            raise SourceError(f"{self.root / 'meta'}: the tasks table has no {exc.args[0]!r}") from None

    def _tasks(self) -> dict[int, str]:
        if self.version == "v3.0":
            path = self.root / "meta" / "tasks.parquet"
            try:
                table = pq.read_table(path)
            except (OSError, ValueError) as exc:
                raise SourceError(f"{path}: cannot read ({exc})") from None
            text = table.column("task").to_pylist() if "task" in table.column_names else None
            if text is None:  # pandas wrote the task strings as the index
                text = table.column("__index_level_0__").to_pylist()
            return dict(zip(table.column("task_index").to_pylist(), text))
        rows = _read_jsonl(self.root / "meta" / "tasks.jsonl")
        return {int(r["task_index"]): r["task"] for r in rows}

    def episodes(self) -> list[SourceEpisode]:
        try:
            return self._episodes_v3() if self.version == "v3.0" else self._episodes_v2()
        except KeyError as exc:
            where = "meta/episodes/" if self.version == "v3.0" else "meta/episodes.jsonl"
            raise SourceError(f"{self.root / where}: an episode row has no {exc.args[0]!r}") from None

    def _episodes_v2(self) -> list[SourceEpisode]:
        chunks = int(self.info.get("chunks_size", 1000))
        out = []
        for row in sorted(_read_jsonl(self.root / "meta" / "episodes.jsonl"), key=lambda r: r["episode_index"]):
            e = int(row["episode_index"])
            chunk = e // chunks
            videos = {k: VideoRef(self._path("video_path", episode_chunk=chunk, video_key=k, episode_index=e), 0.0)
                      for k in self.video_keys}
            out.append(SourceEpisode(e, int(row["length"]), list(row.get("tasks") or []),
                                     self._path("data_path", episode_chunk=chunk, episode_index=e), videos))
        return out

    def _path(self, field: str, **values) -> Path:
        """info.json's path template `field` filled in; a template LeRobot could not fill is one line."""
        template = self.info[field]
        try:
            return self.root / template.format(**values)
        except KeyError as exc:
            raise SourceError(f"{self.root / 'meta/info.json'}: {field} {template!r} names {{{exc.args[0]}}}, which "
                              f"LeRobot {self.version} does not fill (it fills {', '.join(values)})") from None
        except (IndexError, ValueError) as exc:
            raise SourceError(f"{self.root / 'meta/info.json'}: {field} {template!r} is not a path template "
                              f"({exc})") from None

    def _episodes_v3(self) -> list[SourceEpisode]:
        files = sorted((self.root / "meta" / "episodes").glob("*/*.parquet"))
        if not files:
            raise SourceError(f"{self.root / 'meta/episodes'}: no episode files")
        out = []
        for path in files:
            try:
                pf = pq.ParquetFile(path)
                names = [n for n in pf.schema_arrow.names if not n.startswith("stats/")]
                rows = pf.read(columns=names).to_pylist()
            except (OSError, ValueError) as exc:
                raise SourceError(f"{path}: cannot read ({exc})") from None
            for r in rows:
                data = self._path("data_path", chunk_index=r["data/chunk_index"], file_index=r["data/file_index"])
                videos = {}
                for k in self.video_keys:
                    if f"videos/{k}/chunk_index" not in r:  # declared, never recorded: see check_paths
                        continue
                    end = r.get(f"videos/{k}/to_timestamp")
                    videos[k] = VideoRef(self._path("video_path", video_key=k, chunk_index=r[f"videos/{k}/chunk_index"],
                                                    file_index=r[f"videos/{k}/file_index"]),
                                         float(r[f"videos/{k}/from_timestamp"]), None if end is None else float(end))
                out.append(SourceEpisode(int(r["episode_index"]), int(r["length"]), list(r.get("tasks") or []),
                                         data, videos, int(r["dataset_from_index"])))
        return sorted(out, key=lambda e: e.index)


def find_datasets(src: Path) -> list[Path]:
    """SRC itself when it holds meta/info.json, else the dataset folders one or two levels below
    (a hub-style `owner/name` tree), sorted."""
    if (src / "meta" / "info.json").exists():
        return [src]
    if not src.is_dir():
        raise SourceError(f"{src}: no such folder")
    found = sorted({p.parent.parent for p in list(src.glob("*/meta/info.json")) + list(src.glob("*/*/meta/info.json"))})
    if not found:
        raise SourceError(f"{src}: no LeRobot dataset here (no meta/info.json in it or one or two levels below)")
    return found


def _unnamed(root: Path, folder: str, suffix: str, named: set[Path], key: str | None = None) -> list[Path]:
    """Files under `root/folder` that no episode's path names (of camera `key` when given)."""
    base = root / folder
    files = sorted(base.rglob(f"*{suffix}")) if base.is_dir() else []
    return [p for p in files if p not in named and (key is None or key in p.relative_to(base).parts)]


def check_paths(src: LeRobotSource, episodes: list[SourceEpisode]) -> dict[str, str]:
    """Check info.json's path templates against the files, over every episode of the source.

    A template that gives missing paths while the folder holds files it names for no episode is
    a wrong template (or `chunks_size`): one error naming it, not one skip per episode. A declared
    camera with no file at all was never recorded: returned as `{video key: reason}`, for the
    caller to drop on the record. Missing files with no stray ones are the episodes' own defects,
    skipped with their reason."""
    info = src.root / "meta" / "info.json"
    chunking = f", chunks_size {src.info.get('chunks_size', 1000)}" if src.version != "v3.0" else ""

    def refuse(field: str, missing: list[tuple[int, Path]], stray: list[Path]) -> None:
        e, path = missing[0]
        raise SourceError(f"{info}: {field} {src.info[field]!r}{chunking} gives {path.relative_to(src.root)} for "
                          f"episode {e}, which does not exist ({len(missing)} of {len(episodes)} episodes' files "
                          f"are missing), while {stray[0].relative_to(src.root)} is named by no episode: the "
                          "template does not match the files")

    missing = [(e.index, e.data_path) for e in episodes if not e.data_path.exists()]
    stray = _unnamed(src.root, "data", ".parquet", {e.data_path for e in episodes}) if missing else []
    if stray:
        refuse("data_path", missing, stray)
    unrecorded = {}
    for key in src.video_keys:
        refs = [(e.index, e.videos[key].path) for e in episodes if key in e.videos]
        missing = [(i, p) for i, p in refs if not p.exists()]
        if len(missing) < len(refs) or not episodes:
            stray = _unnamed(src.root, "videos", ".mp4", {p for _, p in refs}, key) if missing else []
        else:
            stray = _unnamed(src.root, "videos", ".mp4", set(), key)
            if not stray:
                unrecorded[key] = "declared in info.json, but no episode has a video file for it"
                continue
        if stray:
            refuse("video_path", missing or [(episodes[0].index, src.root / "videos")], stray)
    return unrecorded
