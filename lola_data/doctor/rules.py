"""The doctor's checks as data: each a stated rule, its thresholds, a severity, and the peers'
checks it stands for; a YAML file overrides any threshold or severity, for every dataset or one.

Severity says what a finding means for training: `error`, the frames are wrong (a policy learns
noise from them); `warning`, they are probably wrong or useless for LoLA's sample; `info`, worth
knowing, nothing to remove. The frame-filter file takes `warning` and up by default.

Thresholds are the peers' where a peer has the check (so "recall >= the peer's" compares the same
rule), and stated with their reason where we chose them. The rejected alternative, one hard-coded
constant per check as the peers do, would leave a user whose robot jerks by design (a 3 Hz
dataset) to ignore a check wholesale instead of loosening it for that dataset.

Override file:

    checks:                       # for every dataset
      frozen_action: {min_fraction: 0.1, severity: error}
      camera_frozen: {enabled: false}
    datasets:
      bridge_dataset:             # for one dataset, after the global ones
        gripper_range: {range: [0, 1]}
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field, replace
from pathlib import Path

import yaml

from lola_data.errors import SpecError

SEVERITIES = ("info", "warning", "error")


@dataclass(frozen=True)
class Rule:
    id: str
    klass: str  # the defect class it detects (one class may have several rules)
    severity: str
    rule: str  # the rule in words, `{param}` filled from params
    params: dict = field(default_factory=dict)
    peers: tuple[str, ...] = ()  # the peers' checks of the same class ("tool:CHECK")
    enabled: bool = True

    def text(self) -> str:
        return self.rule.format(**{k: _show(v) for k, v in self.params.items()})

    def __getitem__(self, key: str):
        return self.params[key]


def _show(v) -> str:
    return "/".join(map(str, v)) if isinstance(v, (list, tuple)) else f"{v:g}" if isinstance(v, float) else str(v)


R = Rule
RULES: tuple[Rule, ...] = (
    # --- actions and state (the sampling cache's numeric arrays) ---------------------------
    R("frozen_action", "frozen_action", "warning",
      "the longest run of identical consecutive action vectors (commanded frames only) covers >= {min_fraction} "
      "of the episode and >= {min_frames} frames", {"min_fraction": 0.05, "min_frames": 5},
      ("lerobot-doctor:actions.frozen", "lerobot-doctor:per_episode.frozen")),
    R("frozen_state", "frozen_state", "warning",
      "identical consecutive state vectors for > {min_frames} frames, not touching the episode's first or last "
      "frame (a recorder hiccup; settling at either end is normal)", {"min_frames": 15},
      ("lerobot-lint:FROZEN_STATE",)),
    R("action_jump", "jerky_action", "warning",
      "a step whose absolute action change, averaged over dims, exceeds {z} x the dataset's RMS action change "
      "(commanded steps only)", {"z": 8.0}, ("lerobot-doctor:actions.jumps", "lerobot-doctor:per_episode.jumps")),
    R("state_jump", "jerky_action", "warning",
      "a state dim (not a gripper) jumps in one frame by more than {range_fraction} of its range in the episode and "
      "more than {typical_steps} x its mean step in the dataset, and the jump is not an angle wrap",
      {"range_fraction": 0.5, "typical_steps": 10.0},
      ("lerobot-lint:DISCONTINUITY", "lerobot-lint:JITTER")),
    R("angle_wrap", "angle_wrap", "error",
      "an angle dim (named roll/pitch/yaw/joint/angle/theta) changes by more than pi in one frame and by less than "
      "{tolerance} rad once wrapped to (-pi, pi]", {"tolerance": 0.5},
      ("lerobot-lint:DISCONTINUITY",)),
    R("gripper_range", "gripper_range", "error",
      "a gripper dim leaves its documented range: `range` from the rules file, else [0, 1] for *_open actions "
      "(the OXE encoding, 1 = open), else >= 0 for a width or opening", {"range": None}),
    R("gripper_inert", "gripper_inert", "warning",
      "the gripper never moves (range < {epsilon}) in an episode whose instruction says {words}",
      {"epsilon": 1e-6, "words": ["pick", "grasp", "place", "put", "lift", "insert"]},
      ("lerobot-lint:GRIPPER_INERT",)),
    R("stuck_dim", "stuck_dim", "warning",
      "a state dim (not a gripper) that moves in >= {moving_share} of the dataset's episodes never moves in this "
      "one while other dims do (a stuck or disconnected joint)", {"moving_share": 0.5},
      ("lerobot-lint:DEAD_JOINT", "lerobot-doctor:anomalies.stuck", "robovet:DATA-108")),
    R("saturated", "saturated", "warning",
      "a state dim (not a gripper) sits at its episode min or max while its action commands it further, on more "
      "than {fraction} of the episode's frames; a dim no action names: at its min or max on that many (info)",
      {"fraction": 0.3},
      ("lerobot-lint:SATURATED_JOINT", "lerobot-doctor:actions.clipping")),
    R("action_state_mismatch", "action_state_mismatch", "warning",
      "the action does not move the state as its encoding says: for delta_X actions, corr(a[t], X[t+1] - X[t]) < "
      "{min_corr_delta}; for absolute X actions, corr(a[t], X[t+1]) < {min_corr_absolute}; over dims that move",
      {"min_corr_delta": 0.3, "min_corr_absolute": 0.8}, ("lerobot-lint:ACTION_STATE_DIVERGENCE",)),
    # --- timing (the parquet's timestamp column, read without video) ------------------------
    R("timestamp_drift", "timestamp_drift", "error",
      "a frame's timestamp differs from frame_index / fps by more than {tolerance_s} s (LeRobot's tolerance_s), "
      "or timestamps do not increase", {"tolerance_s": 1e-4},
      ("robovet:TIME-201", "robovet:TIME-202", "robovet:TIME-204", "lerobot-lint:TIMESTAMP_NON_MONOTONIC",
       "lerobot-lint:FRAME_DROPS", "lerobot-lint:FPS_MISMATCH", "lerobot-doctor:temporal")),
    # --- episodes --------------------------------------------------------------------------
    R("short_episode", "short_episode", "warning",
      "the episode lasts less than {min_seconds} s or {min_frames} frames", {"min_seconds": 1.0, "min_frames": 15},
      ("lerobot-lint:SHORT_EPISODE", "lerobot-doctor:episodes.short")),
    R("duration_outlier", "duration_outlier", "info",
      "the episode's length is more than {z} standard deviations from the dataset's mean", {"z": 3.0},
      ("lerobot-lint:DURATION_OUTLIER", "lerobot-doctor:episodes.outlier")),
    R("duplicate_episode", "duplicate_episode", "error",
      "the episode's state and action equal an earlier episode's within {atol} everywhere (the later copy is "
      "flagged)", {"atol": 1e-6}, ("lerobot-doctor:anomalies.duplicates",)),
    # --- language --------------------------------------------------------------------------
    R("instruction_missing", "instruction_missing", "error",
      "a frame's instruction is empty or blank", {}, ("lerobot-lint:MISSING_TASK",)),
    R("placeholder_instruction", "placeholder_instruction", "error",
      "the instruction is a placeholder: shorter than {min_chars} letters, a stock word ({words}), or only digits "
      "and punctuation", {"min_chars": 3, "words": ["test", "asdf", "todo", "tbd", "n/a", "na", "xxx",
                                                    "placeholder", "none", "null", "nan", "default", "task",
                                                    "instruction", "dummy", "foo", "bar", "lorem ipsum", "untitled"]},
      ("lerobot-lint:MISSING_TASK",)),
    R("instruction_shared", "instruction_shared", "error",
      "one episode-level instruction names episodes of different source tasks (the converter's task_id in lola/): "
      "the text cannot tell the policy which task to do", {}),
    # --- LoLA's sample ---------------------------------------------------------------------
    R("history_clamped", "history_clamped", "warning",
      "more than {episode_fraction} of the episode's anchors have more than {clamped_fraction} of their "
      "{frames}-frame history (every {spacing} frames, or the spec's) before the episode start",
      {"frames": 25, "spacing": 1, "clamped_fraction": 0.5, "episode_fraction": 0.5}),
    R("horizon_past_end", "horizon_past_end", "warning",
      "more than {episode_fraction} of the episode's anchors have more than {past_fraction} of their "
      "{horizon}-step action chunk past the episode end", {"horizon": 16, "past_fraction": 0.5,
                                                            "episode_fraction": 0.5}),
    # --- cameras (the sampling cache's small renditions, no video decode) -------------------
    R("camera_black", "camera_black", "error",
      "a camera frame's mean brightness is below {max_mean} of full scale (a warning unless >= {error_share} of the "
      "episode's frames are)", {"max_mean": 10 / 255, "error_share": 0.5},
      ("lerobot-lint:DEGENERATE_IMAGE",)),
    R("camera_overexposed", "camera_overexposed", "error",
      "a camera frame's mean brightness is above {min_mean} of full scale (a warning unless >= {error_share} of the "
      "episode's frames are)", {"min_mean": 245 / 255, "error_share": 0.5},
      ("lerobot-lint:DEGENERATE_IMAGE",)),
    R("camera_flat", "camera_flat", "warning",
      "a camera frame's pixel standard deviation is below {max_std} of full scale (a blank feed)",
      {"max_std": 2 / 255}, ("lerobot-lint:DEGENERATE_IMAGE",)),
    R("camera_frozen", "camera_frozen", "warning",
      "a camera's consecutive frames differ (mean absolute) by less than {max_diff} of full scale or {relative} x "
      "the camera's median change, for >= {min_frames} frames and {min_seconds} s, while another camera's frames "
      "change (one camera: while the state moves)", {"max_diff": 0.5 / 255, "relative": 0.3, "min_frames": 5,
                                                      "min_seconds": 1.0},
      ("lerobot-lint:FROZEN_CAMERA",)),
)
BY_ID = {r.id: r for r in RULES}


@dataclass(frozen=True)
class RuleBook:
    """The rules in force: the defaults, then a file's global overrides, then its per-dataset ones."""

    rules: dict[str, Rule]
    per_dataset: dict[str, dict[str, Rule]] = field(default_factory=dict)
    source: str | None = None

    def for_dataset(self, name: str) -> dict[str, Rule]:
        return {**self.rules, **self.per_dataset.get(name, {})}

    def to_json(self) -> dict:
        out = {r.id: {"class": r.klass, "severity": r.severity, "enabled": r.enabled, "rule": r.text(),
                      "params": r.params, "peers": list(r.peers)} for r in self.rules.values()}
        return {"source": self.source, "checks": out,
                "datasets": {n: {i: {"severity": r.severity, "enabled": r.enabled, "params": r.params}
                                 for i, r in rs.items()} for n, rs in self.per_dataset.items()}}


def _override(rule: Rule, raw, where: str, at: str) -> Rule:
    if not isinstance(raw, dict):
        raise SpecError(where, None, at, f"expected a mapping of thresholds, got {raw!r}")
    params = dict(rule.params)
    severity, enabled = rule.severity, rule.enabled
    for key, value in raw.items():
        if key == "severity":
            if value not in SEVERITIES:
                raise SpecError(where, None, f"{at}.severity", f"{value!r} is not one of {', '.join(SEVERITIES)}")
            severity = value
        elif key == "enabled":
            if not isinstance(value, bool):
                raise SpecError(where, None, f"{at}.enabled", f"expected true or false, got {value!r}")
            enabled = value
        elif key not in params:
            known = ", ".join(["severity", "enabled", *params])
            raise SpecError(where, None, f"{at}.{key}", f"no such threshold (this check has: {known})")
        elif not _same_kind(params[key], value, key):
            raise SpecError(where, None, f"{at}.{key}", f"expected {_kind(params[key], key)}, got {value!r}")
        else:
            params[key] = value
    return replace(rule, params=params, severity=severity, enabled=enabled)


def _kind(default, key: str) -> str:
    if key == "range":
        return "[low, high] numbers"
    return "a list of words" if isinstance(default, list) else "a number"


def _same_kind(default, value, key: str) -> bool:
    if key == "range":
        return value is None or (isinstance(value, list) and len(value) == 2
                                 and all(isinstance(v, (int, float)) for v in value) and value[0] < value[1])
    if isinstance(default, list):
        return isinstance(value, list) and all(isinstance(v, str) for v in value)
    return isinstance(value, (int, float)) and not isinstance(value, bool) and value >= 0


def _overrides(base: dict[str, Rule], raw, where: str, field_name: str) -> dict[str, Rule]:
    if not isinstance(raw, dict):
        raise SpecError(where, None, field_name, f"expected a mapping of check names, got {raw!r}")
    out = {}
    for cid, body in raw.items():
        if cid not in base:
            close = difflib.get_close_matches(str(cid), list(base), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise SpecError(where, None, f"{field_name}.{cid}", f"no such check{hint}")
        out[cid] = _override(base[cid], body, where, f"{field_name}.{cid}")
    return out


def load_rules(path: Path | None) -> RuleBook:
    """The default rules, or those with `path`'s overrides applied (a bad key is one line naming it)."""
    rules = {r.id: r for r in RULES}
    if path is None:
        return RuleBook(rules)
    try:
        raw = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as e:
        raise SpecError(str(path), None, "", f"cannot read the rules file: {str(e).splitlines()[0]}") from None
    if not isinstance(raw, dict) or set(raw) - {"checks", "datasets"}:
        raise SpecError(str(path), None, "", "expected the keys `checks` and/or `datasets` only")
    rules.update(_overrides(rules, raw.get("checks", {}), str(path), "checks"))
    per = {}
    datasets = raw.get("datasets", {})
    if not isinstance(datasets, dict):
        raise SpecError(str(path), None, "datasets", "expected a mapping of dataset names")
    for name, body in datasets.items():
        per[str(name)] = _overrides(rules, body, str(path), f"datasets.{name}")
    return RuleBook(rules, per, str(path))
