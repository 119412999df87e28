"""The LeRobot peer's configuration (lola_data/stream/lerobot_peer.py), read off our own stream
plan so that both sides build the same sample from the same anchors."""

from __future__ import annotations

from lola_data.stream.loader import StreamPlan


def anchor_rows(plan: StreamPlan, first_step: int, steps: int) -> list[int]:
    """Global frame rows (LeRobot's dataset index) of the single-dataset plan's steps."""
    src = plan.assembler.sources[0]
    rows = []
    for step in range(first_step, first_step + steps):
        r = plan.schedule.rows(step)
        rows += [int(src.episodes[e, 0] + f) for e, f in zip(r.episode, r.frame)]
    return rows


def peer_config(plan: StreamPlan, warmup: list[int], anchors: list[int], *, repeats: int = 1, cold: str = "none",
                batch: int | None = None, workers: int = 0, video_backend: str | None = None) -> dict:
    """`video_backend` None leaves LeRobot on its own default (torchcodec where it loads), as its users run it."""
    if len(plan.assembler.sources) != 1:
        raise ValueError("the LeRobot peer reads one dataset")
    src, s = plan.assembler.sources[0], plan.spec.sample
    cameras = src.cache.manifest["cameras"]

    def key(cam: str | None) -> str | None:
        return None if cam is None else cameras[cam]["key"]

    if s.resize != "stretch":
        raise ValueError(f"the peer resizes by stretching; the spec asks for {s.resize!r}")
    if src.history_camera is None:
        raise ValueError(f"{src.root}: the peer needs a history camera")
    return {"root": str(src.root), "views": [key(c) for c in src.slots], "history_key": key(src.history_camera),
            "history_dt": [float(x) for x in src.history_dt], "horizon": src.horizon, "image_size": s.image_size,
            "history_size": s.history_size, "state_width": s.state_width, "action_width": s.action_width,
            "normalization": s.normalization, "warmup": warmup, "anchors": anchors, "repeats": repeats,
            "cold": cold, "batch": batch or plan.global_batch, "workers": workers,
            "video_backend": video_backend}
