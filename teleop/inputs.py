"""Where Joy messages come from: a script (tests and demos), a replay of recorded /joy, or a real
gamepad through pygame (the optional `gamepad` extra). Each source yields raw (axes, buttons)
in its profile's layout, exactly what a ROS 2 joy driver would publish.

Script format (YAML): a list of segments held for `seconds`; sticks/triggers by logical name,
buttons as a list (pressed for the whole segment). The list alone, or under `steps:` beside a
`profile:`:

    profile: sdl
    steps:
      - {seconds: 1.0, left_y: 0.6}            # forward
      - {seconds: 0.15, buttons: [a]}          # toggle the gripper
      - {seconds: 1.0, right_trigger: 1.0}     # up
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np
import yaml

from lola_data.errors import LolaDataError
from teleop.profiles import BUTTONS, PROFILES, STICKS, TRIGGERS


class JoySource(Protocol):
    profile: str

    def read(self, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Raw (axes, buttons) at time t (seconds since start); None when the source is exhausted."""


class ScriptedInput:
    def __init__(self, path: str | Path | None = None, *, steps: list[dict] | None = None, profile: str = "sdl"):
        if path is not None:
            try:
                doc = yaml.safe_load(Path(path).read_text()) or {}
            except (OSError, yaml.YAMLError) as exc:
                raise LolaDataError(f"{path}: cannot read the input script ({exc})") from exc
            if isinstance(doc, list):
                steps = doc
            elif isinstance(doc, dict):
                steps, profile = doc.get("steps", []), doc.get("profile", profile)
            else:
                raise LolaDataError(f"{path}: an input script is a list of steps or a mapping with steps:")
            if not steps:
                raise LolaDataError(f"{path}: the input script has no steps")
        if profile not in PROFILES:
            raise LolaDataError(f"unknown controller profile {profile!r} (known: {', '.join(PROFILES)})")
        self.profile, self.segments, t = profile, [], 0.0
        known = set(STICKS) | set(TRIGGERS) | {"seconds", "buttons"}
        for i, s in enumerate(steps or []):
            bad = set(s) - known
            if bad or "seconds" not in s or set(s.get("buttons", [])) - set(BUTTONS):
                raise LolaDataError(f"{path or 'script'}: step {i}: needs seconds, and only {', '.join(sorted(known))}; "
                                    f"buttons from {', '.join(BUTTONS)} (got {s})")
            controls = {k: float(v) for k, v in s.items() if k in STICKS or k in TRIGGERS}
            controls.update({b: 1.0 for b in s.get("buttons", [])})
            t += float(s["seconds"])
            self.segments.append((t, PROFILES[profile].encode(controls)))
        self.duration = t

    def read(self, t: float):
        for end, raw in self.segments:
            if t < end - 1e-9:
                return raw
        return None


class ReplayInput:
    """The /joy messages of a recorded MCAP, replayed at their recorded times."""

    def __init__(self, path: str | Path, profile: str = "sdl"):
        from converters.franka.read import read_episode
        from converters.franka.topics import TopicMap

        ep = read_episode(Path(path), TopicMap(cameras={}), camera_mode="none", required=("joy",), optional=())
        stream = ep.streams["joy"]
        self.profile = ep.metadata.get("controller_profile", profile)
        self.times = (stream.times - stream.times[0]) / 1e9
        self.values = stream.values

    def read(self, t: float):
        if t > self.times[-1] + 0.2:
            return None
        i = max(0, int(np.searchsorted(self.times, t, side="right")) - 1)
        return self.values[i]["axes"], self.values[i]["buttons"]


class GamepadInput:
    """A real controller through pygame's SDL game-controller API (profile `sdl`)."""

    def __init__(self, index: int = 0):
        try:
            import pygame
            from pygame import joystick
        except ImportError as exc:
            raise LolaDataError("the gamepad input needs pygame: pip install 'lola-data[gamepad]'") from exc
        pygame.init()
        joystick.init()
        if joystick.get_count() <= index:
            raise LolaDataError(f"no gamepad {index} found ({joystick.get_count()} connected)")
        self.pad, self.pygame, self.profile = joystick.Joystick(index), pygame, "sdl"

    def read(self, t: float):
        self.pygame.event.pump()
        p = PROFILES["sdl"]
        axes = np.zeros(p.n_axes, np.float32)
        raw = [self.pad.get_axis(i) for i in range(self.pad.get_numaxes())]
        for k in STICKS:  # SDL reports forward/left negative; the ROS SDL driver negates them
            axes[p.axes[k]] = -raw[p.axes[k]] if p.axes[k] < len(raw) else 0.0
        for k in TRIGGERS:  # pygame triggers run -1 (released) .. 1 (pressed)
            v = raw[p.axes[k]] if p.axes[k] < len(raw) else -1.0
            axes[p.axes[k]] = p.trigger_rest + (v + 1) / 2 * (p.trigger_pressed - p.trigger_rest)
        buttons = np.array([self.pad.get_button(i) for i in range(self.pad.get_numbuttons())], np.int32)
        return axes, np.pad(buttons, (0, max(0, p.n_buttons - len(buttons))))[:p.n_buttons]


def open_input(spec: str, profile: str = "sdl") -> JoySource:
    """`scripted:PATH`, `replay:FILE.mcap` or `gamepad[:INDEX]`."""
    kind, _, arg = spec.partition(":")
    if kind == "scripted" and arg:
        return ScriptedInput(arg)
    if kind == "replay" and arg:
        return ReplayInput(arg, profile)
    if kind == "gamepad":
        return GamepadInput(int(arg or 0))
    raise LolaDataError(f"--input {spec!r}: use scripted:PATH, replay:FILE or gamepad[:INDEX]")


