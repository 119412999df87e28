"""Load YAML into plain Python values while remembering the line of every value, so spec
errors can say `mixtures/pretrain.yaml:41: datasets[3].weight: ...`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from lola_data.errors import SpecError

Lines = dict[tuple, int]  # path of keys/indices -> 1-based line


def load(path: Path) -> tuple[Any, Lines]:
    try:
        text = path.read_text()
    except OSError as exc:
        raise SpecError(str(path), None, "", f"cannot read ({exc.strerror})") from exc
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise SpecError(str(path), mark.line + 1 if mark else None, "", f"not valid YAML ({getattr(exc, 'problem', exc)})") from exc
    if root is None:
        raise SpecError(str(path), None, "", "the file is empty")
    constructor = yaml.constructor.SafeConstructor()
    lines: Lines = {}

    def walk(node: yaml.Node, at: tuple) -> Any:
        lines[at] = node.start_mark.line + 1
        if isinstance(node, yaml.MappingNode):
            out: dict = {}
            for knode, vnode in node.value:
                key = constructor.construct_object(knode, deep=True)
                if key in out:
                    raise SpecError(str(path), knode.start_mark.line + 1, dotted(at + (key,)), "given twice")
                out[key] = walk(vnode, at + (key,))
            return out
        if isinstance(node, yaml.SequenceNode):
            return [walk(v, at + (i,)) for i, v in enumerate(node.value)]
        return constructor.construct_object(node, deep=True)

    return walk(root, ()), lines


def dotted(at: tuple) -> str:
    """('datasets', 3, 'weight') -> 'datasets[3].weight'."""
    out = ""
    for part in at:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out
