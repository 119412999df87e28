"""Checks on the language instruction: missing, a placeholder, or one text for unrelated tasks.

The per-frame instruction is the LeRobot task (`task_index`); the episode-level one is what the
converter kept in `lola/` where the source has sub-task segments (AgiBot's task name, Franka's
instruction), else the episode's only task. "Unrelated tasks" needs a task identity that is not
the text itself: the source task id a converter recorded (AgiBot's `task_id`). A dataset without
one cannot be judged, and the report says so rather than calling it clean.
"""

from __future__ import annotations

import re

import numpy as np

from lola_data.doctor.findings import NotApplicable, finding, from_mask
from lola_data.doctor.inputs import DatasetInputs
from lola_data.doctor.rules import Rule

_NO_LETTERS = re.compile(r"^[\W\d_]*$")


def instruction_missing(d: DatasetInputs, r: Rule) -> list:
    blank = np.array([not t.strip() for t in d.tasks], bool)
    mask = blank[d.task_index] if len(blank) else np.ones(d.frames, bool)
    found = from_mask(r, mask, d.episode_of, d.local, lambda e, rows: f"{len(rows)} frame(s) have an empty instruction")
    flagged = {f.episode for f in found}
    for e, text in enumerate(d.episode_instruction):
        if e not in flagged and text is not None and not str(text).strip():
            found.append(finding(r, e, "the episode-level instruction in lola/ is empty"))
    return found


def placeholder(text: str, r: Rule) -> str | None:
    """Why `text` is a placeholder, or None. (Blank text is instruction_missing's.)"""
    t = text.strip().lower()
    if not t:
        return None
    if t in {w.lower() for w in r["words"]}:
        return "a stock placeholder word"
    if _NO_LETTERS.match(t):
        return "no letters"
    if len(re.sub(r"[^a-z]", "", t)) < r["min_chars"]:
        return f"fewer than {r['min_chars']} letters"
    if re.fullmatch(r"(task|episode|demo|instruction)[\s_#-]*\d+", t):
        return "a numbered stand-in"
    return None


def placeholder_instruction(d: DatasetInputs, r: Rule) -> list:
    why = [placeholder(t, r) for t in d.tasks]
    bad = np.array([w is not None for w in why], bool)
    mask = bad[d.task_index] if len(bad) else np.zeros(d.frames, bool)
    found = from_mask(r, mask, d.episode_of, d.local,
                      lambda e, rows: "; ".join(f"{d.tasks[t]!r} ({why[t]})" for t in np.unique(d.task_index[rows])))
    flagged = {f.episode for f in found}
    for e, text in enumerate(d.episode_instruction):
        reason = placeholder(str(text), r) if text is not None else None
        if e not in flagged and reason:
            found.append(finding(r, e, f"episode-level instruction {text!r} ({reason})"))
    return found


def instruction_shared(d: DatasetInputs, r: Rule) -> list:
    known = [(e, str(t).strip().lower(), s) for e, (t, s) in enumerate(zip(d.episode_instruction, d.source_task))
             if t is not None and s is not None]
    if not known:
        raise NotApplicable("no source task id recorded in lola/ (only converters that keep one, such as AgiBot's, "
                            "can tell unrelated tasks apart)")
    by_text: dict[str, set] = {}
    for _, text, source in known:
        by_text.setdefault(text, set()).add(source)
    return [finding(r, e, f"instruction {d.episode_instruction[e]!r} also names source task(s) "
                          f"{', '.join(map(str, sorted(by_text[text] - {s}, key=str)))} (this one: {s})")
            for e, text, s in known if len(by_text[text]) > 1]


CHECKS = {"instruction_missing": instruction_missing, "placeholder_instruction": placeholder_instruction,
          "instruction_shared": instruction_shared}
