"""`lola-data view --spec SPEC --store STORE`: the training stream as a Rerun recording.

The samples are the batches `mix` assembles (`run_mix` hands each one to `StreamLogger.add`
before it takes the next), so the recording holds the very bytes training gets: same plan,
same schedule, same assembler, same workers. Each sample is one step of the `sample` timeline
(its global index in the stream); per sample:

  slots/<slot>          the current view the model gets in that slot (zeros where masked)
  slots/mask            1 where the slot holds a camera, 0 where it is masked; one series per slot
  history/strip         the history frames side by side, oldest first
  history/mask          1 for a real frame, 0 for padding before the episode start; per frame
  history/dt            each history frame's offset from the anchor in seconds; per frame
  actions/normalized    the action chunk as fed, [horizon, action_width]
  actions/mask          its mask (1 real, 0 padding), same shape
  actions/raw           the chunk's real rows and dimensions as stored, before normalization
  state/normalized      the state vector as fed, with state/mask
  sample                dataset, episode, frame, instruction and NaN/inf count, as text

and, once, `mix/report`, `mix/fill_audit` and `mix/filters`: the tables `mix` prints.

Rejected: `rr.log` per sample (one call per entity per sample; Rerun encodes tensors a row at
a time): a first version that logged its tensors so took 7x the mix's time. Each batch goes
column-wise instead (`send_columns`, one call per entity per batch, columns built whole in
view/columns.py), images in chunks of at most CHUNK_BYTES. What remains is the channel
interleaving and Rerun's encoding of 1.4 MB of raw pixels per demo sample: a view of 1,000 demo
samples takes about 2.5x the mix's CPU, over the 2x target (benchmarks/bench_view.py,
docs/benchmarks.md). Lossy thumbnails would be cheaper but would break "the bytes training gets".
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from lola_data.mixture.filters import render_filters
from lola_data.stream.audit import render_audit
from lola_data.stream.loader import StreamPlan
from lola_data.stream.run import MixOptions, render_table, run_mix
from lola_data.view.columns import image_column, interleave, strip, tensor_column
from lola_data.view.recording import recording

TIMELINE = "sample"
# Image chunks of at most this many bytes: Rerun's file writer costs several times more CPU per
# byte on a chunk of a whole batch of histories (60 MB) than on chunks of a few MB
# (benchmarks/bench_view.py); one image larger than this is a chunk of its own
CHUNK_BYTES = 2 << 20


class StreamLogger:
    """Logs batches of the stream into a Rerun recording, column-wise per batch."""

    def __init__(self, rec, plan: StreamPlan):
        import rerun as rr

        self.rr, self.rec, self.plan = rr, rec, plan
        sample = plan.spec.sample
        self.slots = list(sample.views)
        self.sources = {src.index: src for src in plan.assembler.sources}
        self.formats: dict[str, tuple[int, int]] = {}
        hist = [f"h{j:02d}" for j in range(sample.history_frames)]
        for path, names in (("slots/mask", self.slots), ("history/mask", hist), ("history/dt", hist)):
            rec.log(path, rr.SeriesLines(names=names), static=True)

    def add(self, batch: dict, take: int) -> None:
        """Log the first `take` samples of `batch`; everything is copied out before returning,
        since the batch's storage is reused for a later batch."""
        rr, rec = self.rr, self.rec
        gidx = batch["global_index"][:take].numpy().copy()
        index = rr.TimeColumn(TIMELINE, sequence=gidx)
        images = batch["images"][:take].numpy()  # [n, V, 3, H, W]
        _, _, _, h, w = images.shape
        for v, slot in enumerate(self.slots):
            pixels = np.empty((take, h, w, 3), np.uint8)
            for b in range(take):
                interleave(images[b, v], pixels[b])
            self._images(f"slots/{slot}", gidx, pixels)
        hist = batch["history"][:take].numpy()  # [n, N, 3, h, w]
        _, frames, _, h, w = hist.shape
        pixels, scratch = np.empty((take, h, frames * w, 3), np.uint8), np.empty((frames, h, w, 3), np.uint8)
        for b in range(take):
            strip(hist[b], pixels[b], scratch)
        self._images("history/strip", gidx, pixels)
        for path, key in (("slots/mask", "image_mask"), ("history/mask", "history_mask"), ("history/dt", "history_dt")):
            rec.send_columns(path, indexes=[index],
                             columns=rr.Scalars.columns(scalars=batch[key][:take].numpy().astype(np.float64)))
        for path, key, dims in (("actions/normalized", "actions", ["step", "dim"]),
                                ("actions/mask", "action_mask", ["step", "dim"]),
                                ("state/normalized", "state", ["dim"]), ("state/mask", "state_mask", ["dim"])):
            rec.send_columns(path, indexes=[index], columns=[tensor_column(batch[key][:take].numpy(), dims)])
        self._raw_actions(batch, gidx)
        texts = []
        for b in range(take):
            src = self.sources[int(batch["dataset_index"][b])]
            texts.append(f"**{src.name}** episode {int(batch['episode_index'][b])} frame "
                         f"{int(batch['frame_index'][b])} (sample {int(gidx[b])})\n\n"
                         f"instruction: {batch['instruction'][b]!r}\n\n"
                         f"NaN/inf masked: {int(batch['non_finite'][b])}")
        rec.send_columns("sample", indexes=[index],
                         columns=rr.TextDocument.columns(text=texts, media_type=["text/markdown"] * take))

    def _raw_actions(self, batch: dict, gidx: np.ndarray) -> None:
        """The chunk's real steps and dimensions as the store holds them (the sampling cache's
        array, before normalization); one column per chunk shape in the batch."""
        groups: dict[tuple, list] = {}
        for b in range(len(gidx)):
            src = self.sources[int(batch["dataset_index"][b])]
            e, t = int(batch["episode_index"][b]), int(batch["frame_index"][b])
            first, length = (int(x) for x in src.episodes[e])
            raw = np.asarray(src.cache.action[first + t:first + t + min(src.horizon, length - t)], np.float32)
            groups.setdefault(raw.shape, []).append((gidx[b], raw))
        for rows in groups.values():
            index = self.rr.TimeColumn(TIMELINE, sequence=np.array([g for g, _ in rows]))
            self.rec.send_columns("actions/raw", indexes=[index],
                                  columns=[tensor_column(np.stack([r for _, r in rows]), ["step", "dim"])])

    def _images(self, path: str, index: np.ndarray, pixels: np.ndarray) -> None:
        rr = self.rr
        _, h, w, _ = pixels.shape
        if self.formats.get(path) != (h, w):  # static: once per entity, again only if the size changed
            self.rec.log(path, rr.Image.from_fields(format=rr.components.ImageFormat(
                width=w, height=h, color_model="RGB", channel_datatype="U8")), static=True)
            self.formats[path] = (h, w)
        rows = max(1, CHUNK_BYTES // pixels[0].nbytes)
        for k in range(0, len(pixels), rows):
            self.rec.send_columns(path, indexes=[self.rr.TimeColumn(TIMELINE, sequence=index[k:k + rows])],
                                  columns=[image_column(pixels[k:k + rows])])

    def finish(self, report: dict) -> None:
        rr = self.rr
        self.rec.log("mix/report", rr.TextDocument(render_table(report)), static=True)
        if report["fill"]:
            self.rec.log("mix/fill_audit", rr.TextDocument(render_audit(report["fill"])), static=True)
        if report["filters"]:
            self.rec.log("mix/filters", rr.TextDocument(render_filters(report["filters"])), static=True)


def view_stream(spec: Path, store: Path, opt: MixOptions, out: Path | None) -> dict:
    """Run `mix` with `opt` and record every sample it assembles; returns the mix report."""
    plan = StreamPlan(store, spec, opt.batch_size, opt.seed, opt.allow_missing)
    with recording(f"stream {plan.spec.name} seed {plan.seed}", out) as rec:
        logger = StreamLogger(rec, plan)
        report = run_mix(plan, store, replace(opt, index_only=False, on_batch=logger.add))
        logger.finish(report)
    return report
