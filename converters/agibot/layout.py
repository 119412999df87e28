"""Where a raw AgiBot World release keeps things, and which cameras become which views."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from lola_data.errors import LolaDataError

FPS = 30
TOP_DIRS = ("task_info", "observations", "proprio_stats", "parameters")

# camera name (file `<name>_color.mp4`) -> store view; fisheye cameras are opt-in (--cameras)
CAMERAS = {
    "head": "primary",
    "hand_left": "wrist_left",
    "hand_right": "wrist_right",
    "head_center_fisheye": "head_center_fisheye",
    "head_left_fisheye": "head_left_fisheye",
    "head_right_fisheye": "head_right_fisheye",
    "back_left_fisheye": "back_left_fisheye",
    "back_right_fisheye": "back_right_fisheye",
}
DEFAULT_CAMERAS = ("head", "hand_left", "hand_right")


class AgibotError(LolaDataError):
    """The folder is not a raw AgiBot World release, or a task file is malformed."""


class EpisodeSkip(LolaDataError):
    """This episode cannot be converted; the message is the reason."""


@dataclass(frozen=True)
class EpisodeRef:
    task_id: int
    episode_id: int
    meta: dict  # the episode's object from task_<id>.json

    @property
    def key(self) -> str:
        return f"task-{self.task_id:06d}/episode-{self.episode_id:09d}"


class RawRelease:
    def __init__(self, root: str | Path):
        self.root = Path(root)
        missing = [d for d in TOP_DIRS if not (self.root / d).is_dir()]
        if missing:
            raise AgibotError(f"{self.root}: not an AgiBot World raw release (missing {', '.join(d + '/' for d in missing)}; expected "
                              f"{', '.join(d + '/' for d in TOP_DIRS)})")

    def task_ids(self) -> list[int]:
        ids = []
        for p in sorted((self.root / "task_info").glob("task_*.json")):
            try:
                ids.append(int(p.stem.split("_", 1)[1]))
            except ValueError:
                raise AgibotError(f"{p}: task files are named task_<id>.json") from None
        return sorted(ids)

    def task_file(self, task_id: int) -> Path:
        return self.root / "task_info" / f"task_{task_id}.json"

    def episodes(self, task_id: int) -> list[EpisodeRef]:
        path = self.task_file(task_id)
        if not path.exists():
            raise AgibotError(f"{path}: no such task (tasks here: {', '.join(map(str, self.task_ids())) or 'none'})")
        try:
            items = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise AgibotError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from exc
        if not isinstance(items, list):
            raise AgibotError(f"{path}: expected a JSON list of episodes")
        refs = []
        for i, item in enumerate(items):
            if not isinstance(item, dict) or "episode_id" not in item:
                raise AgibotError(f"{path}: item {i} has no episode_id")
            refs.append(EpisodeRef(task_id, int(item["episode_id"]), item))
        return sorted(refs, key=lambda r: r.episode_id)

    def episode_dir(self, ref: EpisodeRef) -> Path:
        return self.root / "observations" / str(ref.task_id) / str(ref.episode_id)

    def video(self, ref: EpisodeRef, camera: str) -> Path:
        return self.episode_dir(ref) / "videos" / f"{camera}_color.mp4"

    def proprio(self, ref: EpisodeRef) -> Path:
        return self.root / "proprio_stats" / str(ref.task_id) / str(ref.episode_id) / "proprio_stats.h5"
