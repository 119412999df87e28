"""`lola-data view STORE/DATASET [--episodes 0,3]`: a dataset's episodes as a Rerun recording.

One recording per dataset, each episode under its own entity prefix so several can be compared
side by side, on two timelines: `frame_index` and `time` (seconds from the episode start, the
stored `timestamp` column). Per episode:

  episode_<e>/observation.images.<camera>  every frame of the camera, decoded from the store
  episode_<e>/observation.state            one scalar series per dimension, named by the
  episode_<e>/action                       feature's `names` (`<key>[i]` where it has none)
  episode_<e>/task                         the frame's task text, logged where it changes
                                           (the instruction, then each sub-task)
  episode_<e>/provenance                   dataset, converter, source episode key, length

Rejected: one recording per episode, as Rerun's own LeRobot loader makes. The Python SDK writes
one recording per file sink, and a view is one `--out` file; the prefixes keep episodes apart.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from tqdm import tqdm

from lola_data.errors import StoreError
from lola_data.store import layout
from lola_data.store import metadata as md
from lola_data.store.reader import DatasetReader
from lola_data.store.seal import read_ledger
from lola_data.view.recording import recording


def series_names(key: str, names, dim: int) -> list[str]:
    """The feature's own names for its dimensions when it lists one per dimension."""
    if isinstance(names, list) and len(names) == dim and all(isinstance(n, str) for n in names):
        return names
    return [f"{key}[{i}]" for i in range(dim)]


def _provenance(reader: DatasetReader, episode: int, key: str | None) -> str:
    path = reader.root / layout.SOURCE_PATH
    source = md.read_json(path) if path.exists() else {}
    ep = reader.episode(episode)
    lines = [f"# {reader.name}, episode {episode}", "",
             f"- frames: {ep.length} at {reader.fps} fps ({ep.length / reader.fps:.2f} s)",
             f"- tasks: {', '.join(repr(t) for t in ep.tasks)}",
             f"- robot type: {reader.info.get('robot_type')}",
             f"- source episode key: {key if key is not None else 'not recorded'}",
             "", "source (lola/source.json):", "", "```json", json.dumps(source, indent=2), "```"]
    return "\n".join(lines)


def view_episodes(dataset: Path, episodes: list[int] | None, out: Path | None, progress: bool = True) -> dict:
    """Log `episodes` (all when None) of the dataset folder; returns {episode: frames logged}."""
    import rerun as rr

    reader = DatasetReader(dataset)
    wanted = list(range(reader.num_episodes)) if episodes is None else list(dict.fromkeys(episodes))
    for e in wanted:
        if not 0 <= e < reader.num_episodes:
            raise StoreError(f"{dataset}: --episodes {e}: the dataset has episodes 0..{reader.num_episodes - 1}")
    ledger = read_ledger(dataset)
    features = reader.features
    visual = [f for f in features.user if f.is_visual]
    vectors = [f for f in features.user if f.key in ("observation.state", "action")]
    logged: dict[int, int] = {}
    with recording(reader.name, out) as rec:
        for e in tqdm(wanted, desc=f"view {reader.name}", unit="ep", disable=not progress):
            prefix = f"episode_{e}"
            columns = [f.key for f in vectors] + ["timestamp", "task_index"] + \
                [f.key for f in visual if not f.is_video]
            frames = reader.frames(e, columns=columns)
            n = len(frames["timestamp"])
            index = [rr.TimeColumn("frame_index", sequence=np.arange(n)),
                     rr.TimeColumn("time", duration=np.asarray(frames["timestamp"], np.float64))]
            for f in visual:
                pixels = (reader.video_frames(e, f.key, np.arange(n)) if f.is_video
                          else np.asarray(frames[f.key]))
                _, h, w, _ = pixels.shape
                rec.log(f"{prefix}/{f.key}", rr.Image.from_fields(format=rr.components.ImageFormat(
                    width=w, height=h, color_model="RGB", channel_datatype="U8")), static=True)
                rec.send_columns(f"{prefix}/{f.key}", indexes=index,
                                 columns=rr.Image.columns(buffer=np.ascontiguousarray(pixels).reshape(n, -1)))
            for f in vectors:
                values = np.asarray(frames[f.key], np.float64).reshape(n, -1)
                rec.log(f"{prefix}/{f.key}", rr.SeriesLines(names=series_names(f.key, f.names, values.shape[1])),
                        static=True)
                rec.send_columns(f"{prefix}/{f.key}", indexes=index, columns=rr.Scalars.columns(scalars=values))
            task = np.asarray(frames["task_index"])
            for t in [0, *np.nonzero(np.diff(task))[0] + 1]:
                rec.set_time("frame_index", sequence=int(t))
                rec.set_time("time", duration=float(frames["timestamp"][t]))
                rec.log(f"{prefix}/task", rr.TextLog(reader.tasks[int(task[t])]))
            rec.log(f"{prefix}/provenance", rr.TextDocument(_provenance(reader, e, ledger.get(e)),
                                                            media_type="text/markdown"), static=True)
            logged[e] = n
    reader.close()
    return logged
