"""Checks on the numeric columns: actions, state and timestamps, as flat vectorized passes.

Each check is `check(d, rule) -> [Finding]` over a `DatasetInputs`; one that cannot apply (no
gripper dim, no action named like a state dim) raises `NotApplicable` with the reason, which the
report prints, so a check that did not run is never mistaken for a clean result.

Dims are recognised by name (the canonical names the converters write): a name containing
`gripper` is a gripper; `delta_X` and `vel_X` actions move state dim `X`; an action named like a
state dim is an absolute target for it; roll/pitch/yaw/joint/angle/theta dims are angles.
"""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np

from lola_data.doctor.findings import NotApplicable, finding, from_mask, ranges, runs
from lola_data.doctor.inputs import DatasetInputs
from lola_data.doctor.rules import Rule

ANGLE = re.compile(r"(roll|pitch|yaw|joint|angle|theta)", re.I)
DELTA = ("delta_", "vel_")
WRAP_TOLERANCE = 0.5  # rad: a step within this of a whole turn is a wrap, not a motion


def _grippers(names: list[str]) -> list[int]:
    return [i for i, n in enumerate(names) if "gripper" in n.lower()]


def _step_same(values: np.ndarray, first: np.ndarray) -> np.ndarray:
    """bool [F]: row t equals row t - 1 in every dim (False on each episode's first frame)."""
    same = np.zeros(len(values), bool)
    if len(values) > 1:
        same[1:] = np.all(values[1:] == values[:-1], axis=1)
    return same & ~first


def _per_episode(d: DatasetInputs, x: np.ndarray, how) -> np.ndarray:
    """Per-episode reduction of a [F, D] array (`np.maximum`, `np.minimum` or `np.add`)."""
    return how.reduceat(x, d.episodes[:, 0], axis=0)


def _runs_found(d: DatasetInputs, rule: Rule, same: np.ndarray, keep, what: str) -> list:
    """Findings for runs of repeated rows; `keep(episode, start, frames)` says which runs count.
    A run of k repeats is k + 1 identical frames, from the frame before the first repeat."""
    starts, lengths = runs(same, d.first)
    out: dict[int, list] = {}
    for row, k in zip(starts.tolist(), lengths.tolist()):
        e = int(d.episode_of[row])
        start = int(d.local[row]) - 1
        if keep(e, start, k + 1):
            out.setdefault(e, []).append((start, start + k + 1))
    return [finding(rule, e, f"{what} identical for {max(b - a for a, b in rs)} consecutive frames "
                    f"(frames {rs[0][0]}..{rs[-1][1] - 1})", rs) for e, rs in out.items()]


def _need_action(d: DatasetInputs) -> None:
    if d.action.shape[1] == 0:  # np.all over no dims is True: every frame would read as repeated
        raise NotApplicable("the dataset has no action")


def frozen_action(d: DatasetInputs, r: Rule) -> list:
    _need_action(d)
    same = _step_same(d.action, d.first)
    if d.commanded is not None:  # a held (uncommanded) value repeats by design
        same &= d.commanded.any(axis=1)
    lengths = d.episodes[:, 1]
    return _runs_found(d, r, same, lambda e, s, n: n >= r["min_frames"] and (n - 1) / lengths[e] >= r["min_fraction"],
                       "action")


def frozen_state(d: DatasetInputs, r: Rule) -> list:
    if d.state.shape[1] == 0:
        raise NotApplicable("the dataset has no observation.state")
    lengths = d.episodes[:, 1]
    return _runs_found(d, r, _step_same(d.state, d.first),
                       lambda e, s, n: n > r["min_frames"] and s > 0 and s + n < lengths[e], "state")


def action_jump(d: DatasetInputs, r: Rule) -> list:
    _need_action(d)
    diff = np.zeros_like(d.action)
    diff[1:] = np.abs(np.diff(d.action, axis=0))
    counted = np.ones_like(diff, bool)
    counted[d.first] = False
    if d.commanded is not None:  # a command resuming after held values is not a jump of the robot
        counted[1:] &= d.commanded[1:] & d.commanded[:-1]
        counted[0] = False
    diff[~counted] = 0
    moving = counted.any(axis=1)
    # the RMS step, not lerobot-doctor's std of steps: a constant-speed ramp has a std of ~0 and
    # would make every rounding wobble a jump
    sigma = np.array([np.sqrt(np.mean(diff[counted[:, j], j] ** 2)) if counted[:, j].any() else 1.0
                      for j in range(diff.shape[1])])
    sigma[sigma == 0] = 1.0
    z = (diff / sigma).mean(axis=1)
    return from_mask(r, (z > r["z"]) & moving, d.episode_of, d.local,
                     lambda e, rows: f"{len(rows)} action jump(s), up to {z[rows].max():.1f} x the dataset's RMS "
                                     f"action change")


def _wrapped(x: np.ndarray) -> np.ndarray:
    return (x + np.pi) % (2 * np.pi) - np.pi


def _deltas(values: np.ndarray, first: np.ndarray) -> np.ndarray:
    out = np.zeros_like(values)
    out[1:] = np.diff(values, axis=0)
    out[first] = 0
    return out


def state_jump(d: DatasetInputs, r: Rule) -> list:
    dims = [i for i, n in enumerate(d.state_names) if "gripper" not in n.lower()]
    if not dims:
        raise NotApplicable("the dataset has no non-gripper state dims")
    s = d.state[:, dims]
    span = (_per_episode(d, s, np.maximum) - _per_episode(d, s, np.minimum))[d.episode_of]
    step = _deltas(s, d.first)
    wrap = (np.abs(step) > np.pi) & (np.abs(_wrapped(step)) < WRAP_TOLERANCE)
    typical = np.abs(step[~d.first]).mean(axis=0) if (~d.first).any() else np.zeros(len(dims))
    jump = (np.abs(step) > r["range_fraction"] * span) & (np.abs(step) > r["typical_steps"] * typical) & ~wrap
    names = np.array(d.state_names)[dims]
    return from_mask(r, jump.any(axis=1), d.episode_of, d.local,
                     lambda e, rows: f"state {', '.join(sorted(set(names[np.nonzero(jump[rows])[1]])))} jumps by more "
                                     f"than {r['range_fraction']:g} of its range in one frame at frame(s) "
                                     f"{', '.join(map(str, d.local[rows][:5]))}")


def angle_wrap(d: DatasetInputs, r: Rule) -> list:
    found = []
    for key, values, names in (("state", d.state, d.state_names), ("action", d.action, d.action_names)):
        dims = [i for i, n in enumerate(names) if ANGLE.search(n) and "gripper" not in n.lower()]
        if not dims:
            continue
        x = values[:, dims]
        delta = np.array([names[i].startswith(DELTA) for i in dims])
        step = np.where(delta, x, _deltas(x, d.first))  # a delta action is itself a step
        wrap = (np.abs(step) > np.pi) & (np.abs(_wrapped(step)) < r["tolerance"])
        picked = np.array(names)[dims]
        found.append((key, wrap, picked))
    if not found:
        raise NotApplicable("no dim is named as an angle (roll, pitch, yaw, joint, angle, theta)")
    mask = np.zeros(d.frames, bool)
    for _, wrap, _ in found:
        mask |= wrap.any(axis=1)

    def describe(e, rows):
        hit = [f"{key} {n}" for key, wrap, names in found for n in names[np.nonzero(wrap[rows].any(axis=0))[0]]]
        return f"{', '.join(hit)} wraps by 2 pi at frame(s) {', '.join(map(str, d.local[rows][:5]))}"
    return from_mask(r, mask, d.episode_of, d.local, describe)


def _gripper_range(r: Rule, key: str, name: str) -> tuple[float, float, str] | None:
    """The range a gripper dim is documented to have, or None: an inferred range (the dataset's
    quantiles) was tried and rejected, since a gripper that is open 99% of the time puts every
    honest grasp outside it."""
    n = name.lower()
    if r["range"] is not None:
        lo, hi = r["range"]
        return float(lo), float(hi), "the rules file's"
    if key == "action" and n.endswith("_open"):
        return 0.0, 1.0, "the encoding's [0, 1], 1 = open"
    if any(w in n for w in ("width", "opening", "_mm")):
        return 0.0, np.inf, "a width is never negative"
    return None


def gripper_range(d: DatasetInputs, r: Rule) -> list:
    seen = []
    for key, values, names in (("state", d.state, d.state_names), ("action", d.action, d.action_names)):
        for i in _grippers(names):
            bounds = _gripper_range(r, key, names[i])
            if bounds is not None:
                lo, hi, source = bounds
                seen.append((f"{key} {names[i]}", (values[:, i] < lo) | (values[:, i] > hi), lo, hi, source))
    if not seen:
        raise NotApplicable("no gripper dim with a documented range (a *_open action, a width, or `range:` in the "
                            "rules file)")
    mask = np.any([out for _, out, *_ in seen], axis=0)
    return from_mask(r, mask, d.episode_of, d.local,
                     lambda e, rows: "; ".join(f"{n} outside [{lo:.4g}, {hi:.4g}] ({source}) on {int(out[rows].sum())} "
                                               "frame(s)" for n, out, lo, hi, source in seen if out[rows].any()))


def gripper_inert(d: DatasetInputs, r: Rule) -> list:
    key, values, names = ("state", d.state, d.state_names)
    dims = _grippers(names)
    if not dims:
        key, values, names = ("action", d.action, d.action_names)
        dims = _grippers(names)
    if not dims:
        raise NotApplicable("no gripper dim (none named *gripper*)")
    g = values[:, dims[0]:dims[0] + 1]
    span = (_per_episode(d, g, np.maximum) - _per_episode(d, g, np.minimum))[:, 0]
    words = [re.compile(rf"\b{re.escape(w.lower())}") for w in r["words"]]

    def said(text: str) -> str | None:
        return next((w.pattern[2:] for w in words if w.search(text.lower())), None)
    by_task = [said(t) for t in d.tasks]  # per task text once, not per frame
    frame_says = np.array([w is not None for w in by_task], bool)[d.task_index] if d.tasks else np.zeros(d.frames, bool)
    episode_says = np.add.reduceat(frame_says.astype(np.int64), d.episodes[:, 0]) > 0
    out = []
    for e in np.nonzero(span < r["epsilon"])[0]:
        text = d.episode_instruction[e]
        word = said(text) if text else None
        if word is None and episode_says[e]:
            word = next(by_task[t] for t in np.unique(d.task_index[d.episodes[e, 0]:d.episodes[e].sum()])
                        if by_task[t] is not None)
        if word is not None:
            out.append(finding(r, e, f"{key} {names[dims[0]]} never moves, but the instruction says {word!r}"))
    return out


def stuck_dim(d: DatasetInputs, r: Rule) -> list:
    if d.state.shape[1] == 0 or len(d.episodes) < 3:
        raise NotApplicable("needs observation.state and at least 3 episodes")
    span = _per_episode(d, d.state, np.maximum) - _per_episode(d, d.state, np.minimum)
    span[:, _grippers(d.state_names)] = 1.0  # a gripper left open all episode is gripper_inert's question
    moving = span > 1e-9
    share = moving.mean(axis=0)
    stuck = ~moving & (share >= r["moving_share"]) & moving.any(axis=1, keepdims=True)
    return [finding(r, e, f"state {', '.join(d.state_names[i] for i in np.nonzero(stuck[e])[0])} never moves (it "
                          f"moves in {share[np.nonzero(stuck[e])[0][0]]:.0%} of episodes)")
            for e in np.nonzero(stuck.any(axis=1))[0]]


def _more_than_two_values(x: np.ndarray) -> bool:
    """Some value lies strictly between the min and the max: O(F), where np.unique sorts."""
    lo, hi = x.min(initial=np.inf), x.max(initial=-np.inf)
    return bool(((x > lo) & (x < hi)).any())


def _pinned(d: DatasetInputs, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """bool [F, D] each: the value sits at its episode max / min (dims that move in the episode)."""
    hi, lo = _per_episode(d, x, np.maximum), _per_episode(d, x, np.minimum)
    eps = (1e-6 * np.maximum(1.0, np.abs(hi - lo)))[d.episode_of]
    moves = ((hi - lo) > 1e-6)[d.episode_of]
    return (np.abs(x - hi[d.episode_of]) < eps) & moves, (np.abs(x - lo[d.episode_of]) < eps) & moves


def _share_findings(d: DatasetInputs, r: Rule, pinned: np.ndarray, label, severity: str) -> list:
    share = np.add.reduceat(pinned.astype(np.float64), d.episodes[:, 0], axis=0) / d.episodes[:, 1:2]
    out = []
    for e, j in zip(*np.nonzero(share > r["fraction"])):
        rows = np.nonzero(pinned[:, j] & (d.episode_of == e))[0]
        out.append(replace(finding(r, e, label(j, share[e, j]), ranges(d.local[rows])), severity=severity))
    return out


def saturated(d: DatasetInputs, r: Rule) -> list:
    """A state dim with an action that names it is saturated where it sits at its episode extreme
    while the action keeps commanding it further (a delta pushing outward, a target beyond it):
    that tells a limit from a pose the operator chose to hold. Dims without such an action get
    lerobot-lint's rule (at the extreme for more than `fraction` of the frames), at info only,
    since holding a pose looks the same."""
    out, judged = [], False
    pairs = [(a, s, delta) for a, s, delta in _pairs(d) if "gripper" not in d.state_names[s].lower()]
    paired, commands = {s for _, s, _ in pairs}, {a for a, _, _ in pairs}
    for a, s, delta in pairs:
        judged = True
        x, act = d.state[:, s:s + 1], d.action[:, a:a + 1]
        at_max, at_min = _pinned(d, x)
        if delta:
            push = 0.1 * np.sqrt(np.mean(act ** 2))
            beyond = (at_max & (act > push)) | (at_min & (act < -push))
        else:
            push = 0.5 * np.sqrt(np.mean(_deltas(x, d.first) ** 2))
            beyond = (at_max & (act > x + push)) | (at_min & (act < x - push))
        out += _share_findings(d, r, beyond, lambda j, share, a=a, s=s: (
            f"state {d.state_names[s]} sits at its episode min or max on {share:.0%} of the frames while "
            f"{d.action_names[a]} commands it further"), r.severity)
    for key, values, names, skip in (("state", d.state, d.state_names, paired),
                                     ("action", d.action, d.action_names, commands)):
        dims = [i for i, n in enumerate(names) if i not in skip and "gripper" not in n.lower()
                and _more_than_two_values(values[:, i])]
        if not dims:
            continue
        judged = True
        at_max, at_min = _pinned(d, values[:, dims])
        out += _share_findings(d, r, at_max | at_min, lambda j, share, names=names, dims=dims, key=key: (
            f"{key} {names[dims[j]]} sits at its episode min or max on {share:.0%} of the frames (no action "
            "names it, so a held pose cannot be told from a limit)"), "info")
    if not judged:
        raise NotApplicable("no dim with more than 2 distinct values")
    return out


def _pairs(d: DatasetInputs) -> list[tuple[int, int, bool]]:
    """(action dim, state dim, is_delta) for every action that names the state dim it moves."""
    where = {n: i for i, n in enumerate(d.state_names)}
    out = []
    for a, n in enumerate(d.action_names):
        for p in DELTA:
            if n.startswith(p) and n[len(p):] in where:
                out.append((a, where[n[len(p):]], True))
        if n in where:
            out.append((a, where[n], False))
    return out


def action_state_mismatch(d: DatasetInputs, r: Rule) -> list:
    pairs = _pairs(d)
    if not pairs:
        raise NotApplicable("no action dim names the state dim it moves (delta_X, vel_X or X itself)")
    last = np.concatenate([d.first[1:], [True]])
    rows = np.nonzero(~last)[0]  # t with a t + 1 in the same episode
    ep = d.episode_of[rows]
    E = len(d.episodes)
    bad: dict[int, list[str]] = {}
    for a, s, delta in pairs:
        x = d.action[rows, a]
        y = d.state[rows + 1, s] - d.state[rows, s] if delta else d.state[rows + 1, s]
        w = np.ones(len(rows)) if d.commanded is None else d.commanded[rows, a].astype(np.float64)
        n = np.bincount(ep, w, E)
        sx, sy = np.bincount(ep, w * x, E), np.bincount(ep, w * y, E)
        sxx, syy, sxy = np.bincount(ep, w * x * x, E), np.bincount(ep, w * y * y, E), np.bincount(ep, w * x * y, E)
        with np.errstate(invalid="ignore", divide="ignore"):
            vx, vy = sxx / n - (sx / n) ** 2, syy / n - (sy / n) ** 2
            corr = (sxy / n - sx * sy / n ** 2) / np.sqrt(vx * vy)
        scale = np.maximum(np.abs(sx / np.maximum(n, 1)), 1.0)
        moves = (n >= 3) & (vx > 1e-12 * scale) & (vy > 1e-12)
        least = r["min_corr_delta"] if delta else r["min_corr_absolute"]
        for e in np.nonzero(moves & (corr < least))[0]:
            rel = f"{d.state_names[s]}[t+1] - {d.state_names[s]}[t]" if delta else f"{d.state_names[s]}[t+1]"
            bad.setdefault(int(e), []).append(f"corr({d.action_names[a]}[t], {rel}) = {corr[e]:.2f} < {least:g}")
    return [finding(r, e, "; ".join(msgs)) for e, msgs in sorted(bad.items())]


def timestamp_drift(d: DatasetInputs, r: Rule) -> list:
    dev = np.abs(d.timestamp - d.frame_index / d.fps)
    back = np.zeros(d.frames, bool)
    back[1:] = np.diff(d.timestamp) <= 0
    back &= ~d.first
    renumbered = d.frame_index != d.local
    mask = (dev > r["tolerance_s"]) | back | renumbered | ~np.isfinite(d.timestamp)

    def describe(e, rows):
        parts = [f"up to {np.nanmax(dev[rows]) * 1e3:.2f} ms off frame_index / fps on {int((dev[rows] > r['tolerance_s']).sum())} frame(s)"]
        if back[rows].any():
            parts.append(f"{int(back[rows].sum())} non-increasing timestamp(s)")
        if renumbered[rows].any():
            parts.append(f"frame_index is not 0..n-1 on {int(renumbered[rows].sum())} frame(s)")
        return "; ".join(parts)
    return from_mask(r, mask, d.episode_of, d.local, describe)


CHECKS = {"frozen_action": frozen_action, "frozen_state": frozen_state, "action_jump": action_jump,
          "state_jump": state_jump, "angle_wrap": angle_wrap, "gripper_range": gripper_range,
          "gripper_inert": gripper_inert, "stuck_dim": stuck_dim, "saturated": saturated,
          "action_state_mismatch": action_state_mismatch, "timestamp_drift": timestamp_drift}
