"""`lola-data edit`: change a store dataset after conversion, as atomically as a write.

`delete_episodes`, `recompute_stats` and `rename_view` rebuild the dataset beside itself and
swap it in with one directory exchange (`in_place.py`), so a kill at any moment leaves the old
dataset or the new one, and re-running the command finishes or redoes it. `split` and `merge`
write new datasets through the store's writer (sealed atomically, resumable). Every edit
re-derives the stats from the frames, keeps the `lola/` sidecar consistent (source keys,
per-episode metadata, provenance plus the edit history) and drops the sampling cache, which
described the old episodes. Video is carried over by packet copy, never re-encoded.
"""

from lola_data.edit.verbs import delete_episodes, merge, recompute_stats, rename_view, split

__all__ = ["delete_episodes", "merge", "recompute_stats", "rename_view", "split"]
