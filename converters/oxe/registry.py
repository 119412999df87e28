"""The OXE registry (registry.yaml) as validated dataclasses, with name resolution by alias."""

from __future__ import annotations

import copy
import difflib
import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from converters.oxe.action_encodings import ACTION_ENCODINGS
from lola_data.errors import LolaDataError

REGISTRY_PATH = Path(__file__).with_name("registry.yaml")
GRIPPER_OPS = ("binarize", "rel2abs", "invert", "clip")
WRAPPERS = ("invert", "float", "quat2euler")
SLOTS = ("primary", "secondary", "wrist")

_PART = re.compile(r"^(?:(?P<wrap>\w+)\((?P<inner>.+)\)|(?P<plain>[^()]+))$")
_SLICE = re.compile(r"^(?P<key>[^\[\]]+)(?:\[(?P<a>-?\d*):(?P<b>-?\d*)\])?$")


class RegistryError(LolaDataError):
    """An unknown dataset name or a malformed registry entry."""


@dataclass(frozen=True)
class Part:
    """One piece of a state or action vector."""

    key: str | None = None  # step key path, "." between levels
    start: int | None = None
    stop: int | None = None
    zeros: int = 0
    const: float | None = None
    wrap: str | None = None

    @classmethod
    def parse(cls, text: str, where: str) -> "Part":
        text = str(text).strip()
        m = _PART.match(text)
        if not m:
            raise RegistryError(f"{where}: cannot parse part {text!r}")
        if m["wrap"]:
            wrap, inner = m["wrap"], m["inner"].strip()
            if wrap == "zeros":
                return cls(zeros=int(inner))
            if wrap == "const":
                return cls(const=float(inner))
            if wrap not in WRAPPERS:
                raise RegistryError(f"{where}: unknown operation {wrap!r} in {text!r} (known: zeros, const, "
                                    f"{', '.join(WRAPPERS)})")
            base = cls.parse(inner, where)
            return cls(base.key, base.start, base.stop, wrap=wrap)
        s = _SLICE.match(m["plain"])
        if not s:
            raise RegistryError(f"{where}: cannot parse part {text!r}")
        to_int = lambda v: int(v) if v not in (None, "") else None  # noqa: E731
        return cls(key=s["key"], start=to_int(s["a"]), stop=to_int(s["b"]))


@dataclass(frozen=True)
class Recipe:
    name: str
    fps: float
    cameras: dict[str, str]
    language_key: str
    language_codepoints: bool
    state: tuple[Part, ...]
    state_names: tuple[str, ...]
    action: tuple[Part, ...]
    action_encoding: str
    gripper: tuple[str, ...] = ()
    relabel: str | None = None
    keep_if: str | None = None
    bgr: tuple[str, ...] = ()
    depth: tuple[str, ...] = ()
    aliases: tuple[str, ...] = ()
    doubt: str | None = None
    raw: dict = field(default_factory=dict, compare=False)

    @property
    def store_fps(self) -> int:
        """Integer fps for the LeRobot part; a non-integer rate is kept in lola/source.json."""
        return max(1, round(self.fps))


def _recipe(name: str, d: dict) -> Recipe:
    where = f"{REGISTRY_PATH.name}: {name}"
    known = {"aliases", "fps", "cameras", "bgr", "depth", "language", "state", "action", "action_encoding", "gripper",
             "relabel", "keep_if", "doubt"}
    unknown = set(d) - known
    if unknown:
        raise RegistryError(f"{where}: unknown field(s) {', '.join(sorted(unknown))}")
    cams = dict(d.get("cameras") or {})
    if not cams or set(cams) - set(SLOTS):
        raise RegistryError(f"{where}: cameras must map some of {', '.join(SLOTS)} to image keys, got {cams}")
    ops = tuple(d.get("gripper") or ())
    if set(ops) - set(GRIPPER_OPS):
        raise RegistryError(f"{where}: unknown gripper operation in {list(ops)} (known: {', '.join(GRIPPER_OPS)})")
    encoding = d.get("action_encoding")
    if encoding not in ACTION_ENCODINGS:
        raise RegistryError(f"{where}: action_encoding must be one of {', '.join(ACTION_ENCODINGS)}, got {encoding!r}")
    state = d.get("state") or {"parts": [], "names": []}
    lang = d.get("language") or {}
    if not isinstance(d.get("fps"), (int, float)) or isinstance(d["fps"], bool) or not d["fps"] > 0:
        raise RegistryError(f"{where}: fps must be a number > 0, got {d.get('fps')!r}")
    return Recipe(name=name, fps=float(d["fps"]), cameras=cams, language_key=lang.get("key", "language_instruction"),
                  language_codepoints=bool(lang.get("codepoints", False)),
                  state=tuple(Part.parse(p, f"{where} state") for p in state.get("parts", [])),
                  state_names=tuple(state.get("names", [])),
                  action=tuple(Part.parse(p, f"{where} action") for p in d["action"]), action_encoding=encoding,
                  gripper=ops,
                  relabel=d.get("relabel"), keep_if=d.get("keep_if"), bgr=tuple(d.get("bgr") or ()),
                  depth=tuple(d.get("depth") or ()), aliases=tuple(d.get("aliases") or ()), doubt=d.get("doubt"),
                  raw=d)


class Registry:
    def __init__(self, overrides: Path | None = None):
        table = yaml.safe_load(REGISTRY_PATH.read_text())
        if overrides is not None:
            extra = yaml.safe_load(Path(overrides).read_text()) or {}
            for name, d in extra.items():
                table[name] = {**copy.deepcopy(table.get(name, {})), **d}  # fields replace fields; a new name adds
        self.recipes = {name: _recipe(name, d) for name, d in table.items()}
        self._names = {n: r.name for r in self.recipes.values() for n in (r.name, *r.aliases)}

    def __len__(self) -> int:
        return len(self.recipes)

    def resolve(self, name: str) -> Recipe | None:
        canonical = self._names.get(name)
        return self.recipes[canonical] if canonical else None

    def get(self, name: str) -> Recipe:
        recipe = self.resolve(name)
        if recipe is None:
            close = difflib.get_close_matches(name, list(self._names), n=3, cutoff=0.5)
            hint = f"; did you mean {', '.join(close)}?" if close else f"; known: {', '.join(sorted(self.recipes))}"
            raise RegistryError(f"unknown OXE dataset {name!r}{hint}")
        return recipe
