"""Mixture specs: which datasets, with what weights, and what one LoLA sample looks like.

A spec is YAML data (see mixtures/*.yaml and docs/mixtures.md). `load_spec` validates every
field and raises `SpecError` naming the file, line and field at fault. The result is frozen
dataclasses; `MixtureSpec.fingerprint` identifies it in checkpoints and reports.
"""

from __future__ import annotations

import difflib
import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

from lola_data.cache.resize import POLICIES as RESIZE_POLICIES
from lola_data.errors import SpecError
from lola_data.mixture import yaml_lines
from lola_data.mixture.filters import IDLE_KEYS, KINDS, LIST_ACTIONS, OPENVLA_NOOP_THRESHOLD, FrameFilter
from lola_data.mixture.yaml_lines import dotted

WEIGHTINGS = ("fraction", "size_scaled")  # paper-style target fractions / Octo-style weight x frames
NORMALIZATIONS = ("mean_std", "q01_q99")


@dataclass(frozen=True)
class SampleSpec:
    views: tuple[str, ...] = ("primary", "secondary", "wrist")  # current-frame view slots, in order
    image_size: int = 224
    history_frames: int = 25
    history_spacing_s: float | None = 0.1  # seconds between history frames, or
    history_spacing_frames: int | None = None  # frames between them (exactly one of the two is set)
    history_view: str = "primary"
    history_size: int = 112
    resize: str = "stretch"
    action_horizon: int = 16
    state_width: int = 32
    action_width: int = 32
    normalization: str = "mean_std"


@dataclass(frozen=True)
class DatasetEntry:
    name: str
    weight: float
    aliases: tuple[str, ...] = ()
    enabled: bool = True
    views: dict[str, str | None] = field(default_factory=dict)  # view slot -> camera; None: none, on purpose
    history_spacing_s: float | None = None
    history_spacing_frames: int | None = None
    action_horizon: int | None = None
    note: str | None = None
    line: int | None = None  # where the entry starts in the spec file
    view_lines: dict[str, int] = field(default_factory=dict)  # view slot -> line of its mapping
    filters: tuple[FrameFilter, ...] = ()  # this dataset's own, after the spec's global ones


@dataclass(frozen=True)
class MixtureSpec:
    name: str
    path: str
    seed: int
    weighting: str
    batch_size: int
    sample: SampleSpec
    datasets: tuple[DatasetEntry, ...]
    note: str | None = None
    lines: dict = field(default_factory=dict, compare=False, repr=False)  # YAML path -> line, for errors
    filters: tuple[FrameFilter, ...] = ()  # applied to every dataset, before its own

    def filters_for(self, entry: DatasetEntry) -> tuple[FrameFilter, ...]:
        return self.filters + entry.filters

    def line_of(self, *at) -> int | None:
        """The line of a field, or of the nearest enclosing one that has a line."""
        return next((self.lines[at[:i]] for i in range(len(at), -1, -1) if at[:i] in self.lines), None)

    @property
    def enabled(self) -> list[DatasetEntry]:
        return [d for d in self.datasets if d.enabled]

    @property
    def total_weight(self) -> float:
        return sum(d.weight for d in self.enabled)

    @property
    def fingerprint(self) -> str:
        def filters(fs: tuple[FrameFilter, ...]) -> list[dict]:
            return [{k: v for k, v in asdict(f).items() if k != "line"} for f in fs]

        def entry(d: DatasetEntry) -> dict:  # an entry without filters hashes as it always did
            out = {k: v for k, v in asdict(d).items() if k not in ("note", "line", "view_lines", "filters")}
            return {**out, "filters": filters(d.filters)} if d.filters else out

        blob = {"name": self.name, "seed": self.seed, "weighting": self.weighting, "sample": asdict(self.sample),
                "datasets": [entry(d) for d in self.datasets]}
        if self.filters:
            blob["filters"] = filters(self.filters)
        return hashlib.sha1(json.dumps(blob, sort_keys=True).encode()).hexdigest()[:16]


class _Reader:
    """Typed, line-aware access to one mapping of the YAML document."""

    def __init__(self, path: Path, lines: yaml_lines.Lines, at: tuple, value: Any):
        self.path, self.lines, self.at = path, lines, at
        if not isinstance(value, dict):
            self.fail(at, f"must be a mapping, got {type(value).__name__}")
        self.value = value

    def fail(self, at: tuple, problem: str):
        line = next((self.lines[at[:i]] for i in range(len(at), -1, -1) if at[:i] in self.lines), None)
        raise SpecError(str(self.path), line, dotted(at), problem)

    def only(self, known: list[str]) -> None:
        for key in self.value:
            if key not in known:
                close = difflib.get_close_matches(str(key), known, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else f" (known: {', '.join(known)})"
                self.fail(self.at + (key,), f"unknown field{hint}")

    def get(self, key: str, kind: type | tuple, default: Any = ..., check: Callable[[Any], str | None] | None = None):
        at = self.at + (key,)
        if key not in self.value:
            if default is ...:
                self.fail(at, "required field is missing")
            return default
        v = self.value[key]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if float in kinds and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        if not isinstance(v, kinds) or (isinstance(v, bool) and bool not in kinds):
            names = " or ".join(k.__name__ for k in kinds)
            self.fail(at, f"must be {names}, got {v!r}")
        problem = check(v) if check else None
        if problem:
            self.fail(at, problem)
        return v

    def sub(self, key: str) -> "_Reader":
        return _Reader(self.path, self.lines, self.at + (key,), self.value.get(key, {}))


def _positive(v) -> str | None:
    return None if v > 0 else f"must be > 0, got {v}"


def _one_of(choices: tuple[str, ...]) -> Callable[[str], str | None]:
    return lambda v: None if v in choices else f"must be one of {', '.join(choices)}, got {v!r}"


def _names(v) -> str | None:
    if not v or not all(isinstance(x, str) and x for x in v):
        return "must be a non-empty list of names"
    return None if len(set(v)) == len(v) else "lists a name twice"


def _sample(r: _Reader) -> SampleSpec:
    d = SampleSpec()
    r.only(["views", "image_size", "history", "resize", "action_horizon", "state_width", "action_width",
            "normalization"])
    h = r.sub("history")
    h.only(["frames", "spacing_s", "spacing", "view", "size"])
    seconds, frames = _spacing(h, "spacing_s", "spacing")
    if seconds is None and frames is None:
        seconds = d.history_spacing_s
    return SampleSpec(
        views=tuple(r.get("views", list, list(d.views), _names)),
        image_size=r.get("image_size", int, d.image_size, _positive),
        history_frames=h.get("frames", int, d.history_frames, _positive),
        history_spacing_s=seconds, history_spacing_frames=frames,
        history_view=h.get("view", str, d.history_view),
        history_size=h.get("size", int, d.history_size, _positive),
        resize=r.get("resize", str, d.resize, _one_of(RESIZE_POLICIES)),
        action_horizon=r.get("action_horizon", int, d.action_horizon, _positive),
        state_width=r.get("state_width", int, d.state_width, _positive),
        action_width=r.get("action_width", int, d.action_width, _positive),
        normalization=r.get("normalization", str, d.normalization, _one_of(NORMALIZATIONS)),
    )


def _spacing(r: _Reader, seconds_key: str, mode_key: str) -> tuple[float | None, int | None]:
    """History spacing as `<seconds_key>: 0.1` or `<mode_key>: {seconds: 0.1}` / `{frames: 1}`."""
    seconds = r.get(seconds_key, float, None, _positive)
    if mode_key not in r.value:
        return seconds, None
    if seconds is not None:
        r.fail(r.at + (mode_key,), f"give {seconds_key} or {mode_key}, not both")
    m = r.sub(mode_key)
    m.only(["seconds", "frames"])
    if len(m.value) != 1:
        m.fail(m.at, "must give exactly one of seconds or frames")
    return m.get("seconds", float, None, _positive), m.get("frames", int, None, _positive)


def _filter(r: _Reader, base: Path) -> FrameFilter:
    kind = r.get("type", str, check=_one_of(KINDS))
    line = r.lines.get(r.at)
    if kind == "idle":
        r.only(["type", "key", "threshold", "window"])
        return FrameFilter("idle", threshold=r.get("threshold", float, check=_positive),
                           window=r.get("window", int, check=_positive),
                           key=r.get("key", str, "action", _one_of(IDLE_KEYS)), line=line)
    if kind == "noop":
        r.only(["type", "threshold", "gripper_dim"])
        return FrameFilter("noop", threshold=r.get("threshold", float, OPENVLA_NOOP_THRESHOLD, _positive),
                           gripper_dim=r.get("gripper_dim", (int, type(None)), -1), line=line)
    r.only(["type", "file", "action"])
    file = Path(r.get("file", str))
    file = file if file.is_absolute() else base / file
    if not file.is_file():
        r.fail(r.at + ("file",), f"{file} does not exist")
    return FrameFilter("list", file=str(file), action=r.get("action", str, "drop", _one_of(LIST_ACTIONS)),
                       digest=hashlib.sha1(file.read_bytes()).hexdigest(), line=line)


def _filters(r: _Reader, key: str, base: Path) -> tuple[FrameFilter, ...]:
    raw = r.get(key, list, [])
    return tuple(_filter(_Reader(r.path, r.lines, r.at + (key, i), f), base) for i, f in enumerate(raw))


def _dataset(r: _Reader, sample: SampleSpec) -> DatasetEntry:
    r.only(["name", "weight", "aliases", "enabled", "views", "history_spacing_s", "history_spacing",
            "action_horizon", "note", "filters"])
    views = r.get("views", dict, {})
    for slot, cam in views.items():
        if slot not in sample.views and slot != sample.history_view:
            r.fail(r.at + ("views", slot), f"is not a view slot of the sample ({', '.join(sample.views)})")
        if cam is not None and (not isinstance(cam, str) or not cam):
            r.fail(r.at + ("views", slot), f"must name a camera (or be null: no camera, on purpose), got {cam!r}")
    seconds, frames = _spacing(r, "history_spacing_s", "history_spacing")
    horizon = r.get("action_horizon", int, None, _positive)
    if horizon is not None and horizon > sample.action_horizon:
        r.fail(r.at + ("action_horizon",), f"{horizon} exceeds the sample's action_horizon {sample.action_horizon}")
    return DatasetEntry(
        name=r.get("name", str), weight=r.get("weight", float, check=_positive),
        aliases=tuple(r.get("aliases", list, [], _names)), enabled=r.get("enabled", bool, True), views=dict(views),
        history_spacing_s=seconds, history_spacing_frames=frames, action_horizon=horizon,
        note=r.get("note", str, None), line=r.lines.get(r.at),
        view_lines={slot: r.lines[r.at + ("views", slot)] for slot in views if r.at + ("views", slot) in r.lines},
        filters=_filters(r, "filters", r.path.parent))


def load_spec(path: str | Path) -> MixtureSpec:
    path = Path(path)
    doc, lines = yaml_lines.load(path)
    top = _Reader(path, lines, (), doc)
    top.only(["name", "seed", "weighting", "batch_size", "sample", "datasets", "note", "filters"])
    sample = _sample(top.sub("sample"))
    raw = top.get("datasets", list, check=lambda v: None if v else "must list at least one dataset")
    datasets = tuple(_dataset(_Reader(path, lines, ("datasets", i), d), sample) for i, d in enumerate(raw))
    seen: dict[str, int] = {}
    for i, d in enumerate(datasets):
        for n in (d.name, *d.aliases):
            if n in seen:
                top.fail(("datasets", i, "name"), f"{n!r} is already listed at datasets[{seen[n]}]")
            seen[n] = i
    spec = MixtureSpec(name=top.get("name", str, path.stem), path=str(path), seed=top.get("seed", int, 0),
                       weighting=top.get("weighting", str, "fraction", _one_of(WEIGHTINGS)),
                       batch_size=top.get("batch_size", int, 256, _positive), sample=sample, datasets=datasets,
                       note=top.get("note", str, None), lines=lines, filters=_filters(top, "filters", path.parent))
    if not spec.enabled:
        top.fail(("datasets",), "every dataset is disabled")
    return spec
