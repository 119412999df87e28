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
        fps = self.info.get("fps")
        if not isinstance(fps, (int, float)) or fps <= 0 or float(fps) != int(fps):
            raise SourceError(f"{self.root / 'meta/info.json'}: fps {fps!r} is not a positive integer "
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
        data_tpl, video_tpl = self.info["data_path"], self.info.get("video_path")
        out = []
        for row in sorted(_read_jsonl(self.root / "meta" / "episodes.jsonl"), key=lambda r: r["episode_index"]):
            e = int(row["episode_index"])
            chunk = e // chunks
            videos = {k: VideoRef(self.root / video_tpl.format(episode_chunk=chunk, video_key=k, episode_index=e), 0.0)
                      for k in self.video_keys}
            out.append(SourceEpisode(e, int(row["length"]), list(row.get("tasks") or []),
                                     self.root / data_tpl.format(episode_chunk=chunk, episode_index=e), videos))
        return out

    def _episodes_v3(self) -> list[SourceEpisode]:
        files = sorted((self.root / "meta" / "episodes").glob("*/*.parquet"))
        if not files:
            raise SourceError(f"{self.root / 'meta/episodes'}: no episode files")
        data_tpl, video_tpl = self.info["data_path"], self.info.get("video_path")
        out = []
        for path in files:
            try:
                pf = pq.ParquetFile(path)
                names = [n for n in pf.schema_arrow.names if not n.startswith("stats/")]
                rows = pf.read(columns=names).to_pylist()
            except (OSError, ValueError) as exc:
                raise SourceError(f"{path}: cannot read ({exc})") from None
            for r in rows:
                data = self.root / data_tpl.format(chunk_index=r["data/chunk_index"], file_index=r["data/file_index"])
                videos = {}
                for k in self.video_keys:
                    videos[k] = VideoRef(self.root / video_tpl.format(video_key=k, chunk_index=r[f"videos/{k}/chunk_index"],
                                                                      file_index=r[f"videos/{k}/file_index"]),
                                         float(r[f"videos/{k}/from_timestamp"]))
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
