"""Reading `.rrd` files back with Rerun's own reader (`rerun.chunk.RrdReader`), for the view tests."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pytest

rr = pytest.importorskip("rerun", reason="the [view] extra (rerun-sdk) is not installed")
from rerun.chunk import RrdReader  # noqa: E402


def recordings(path: Path) -> list[str]:
    return [e.recording_id for e in RrdReader(path).recordings()]


def _store(path: Path, recording: str | None):
    reader = RrdReader(path)
    entry = None if recording is None else next(e for e in reader.recordings() if e.recording_id == recording)
    return reader.store(store=entry)


def entity_rows(path: Path, component: str, recording: str | None = None) -> Counter:
    """entity path -> rows on a timeline that carry `component` (e.g. 'Scalars:scalars')."""
    rows: Counter = Counter()
    for c in _store(path, recording).stream():
        if not c.is_static and component in c.to_record_batch().schema.names:
            rows[c.entity_path] += c.num_rows
    return rows


def values(path: Path, entity: str, component: str, timeline: str, recording: str | None = None) -> dict:
    """timeline value -> the component's value (a list) at that entity, from every chunk."""
    out = {}
    for c in _store(path, recording).stream():
        if c.entity_path != entity or c.is_static:
            continue
        rb = c.to_record_batch()
        if component in rb.schema.names:
            out.update(zip(rb.column(timeline).to_pylist(), rb.column(component).to_pylist()))
    return out


def static_values(path: Path, entity: str, component: str, recording: str | None = None) -> list:
    for c in _store(path, recording).stream():
        if c.entity_path == entity and c.is_static:
            rb = c.to_record_batch()
            if component in rb.schema.names:
                return rb.column(component).to_pylist()[0]
    raise KeyError(f"{entity} has no static {component}")
