"""The paper's Xbox mapping, as velocity commands on the end effector (TCP, base frame).

    left stick      forward/back -> +x/-x, left/right -> +y/-y
    right stick     left/right -> roll +/-, forward/back -> pitch +/-
    triggers        RT -> z up, LT -> z down
    bumpers         LB -> yaw + (counter-clockwise seen from above), RB -> yaw -
    A               toggles the gripper (on the press edge, not while held)
    X               marks a sub-task boundary (press edge)
    B               ends the episode (press edge)
    deadman         optional: motion only while the configured button is held

Sticks and triggers are velocities: per control period the command moves
`max_speed * dt * shaped(axis)`, where `shaped` applies the deadzone and rescales so a full
deflection still reaches 1. The per-step change limit caps each step's translation and
rotation; the workspace box clips the target position.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from teleop import kinematics as kin
from teleop.profiles import PROFILES


@dataclass(frozen=True)
class TeleopConfig:
    profile: str = "sdl"
    deadzone: float = 0.08
    max_linear_speed: float = 0.15  # m/s
    max_angular_speed: float = 0.8  # rad/s
    max_step_linear: float = 0.01  # m per control step (after speed scaling)
    max_step_angular: float = 0.05  # rad per control step
    workspace_min: tuple[float, float, float] = (0.25, -0.35, 0.02)
    workspace_max: tuple[float, float, float] = (0.75, 0.35, 0.55)
    deadman: str | None = None  # e.g. "back": hold to move; None = always enabled


@dataclass
class Command:
    delta: np.ndarray  # [dx, dy, dz, droll, dpitch, dyaw] for this step (base frame)
    gripper_open: bool
    subtask_mark: bool = False
    end_episode: bool = False
    enabled: bool = True


def shaped(x: float, deadzone: float) -> float:
    mag = abs(x)
    return 0.0 if mag <= deadzone else float(np.sign(x) * min(1.0, (mag - deadzone) / (1 - deadzone)))


@dataclass
class XboxMapper:
    cfg: TeleopConfig = field(default_factory=TeleopConfig)
    gripper_open: bool = True
    _held: dict = field(default_factory=dict)

    def _pressed(self, name: str, now: float) -> bool:
        """True on the press edge only."""
        was = self._held.get(name, 0.0)
        self._held[name] = now
        return now > 0 and was == 0

    def step(self, axes: np.ndarray, buttons: np.ndarray, dt: float) -> Command:
        c = PROFILES[self.cfg.profile].decode(axes, buttons)
        if self._pressed("a", c["a"]):
            self.gripper_open = not self.gripper_open
        mark, end = self._pressed("x", c["x"]), self._pressed("b", c["b"])
        enabled = self.cfg.deadman is None or c[self.cfg.deadman] > 0
        dz = self.cfg.deadzone
        lin = np.array([shaped(c["left_y"], dz), shaped(c["left_x"], dz),
                        shaped(c["right_trigger"], dz) - shaped(c["left_trigger"], dz)]) * self.cfg.max_linear_speed * dt
        ang = np.array([shaped(c["right_x"], dz), shaped(c["right_y"], dz), c["lb"] - c["rb"]]) \
            * self.cfg.max_angular_speed * dt
        lin = _cap(lin, self.cfg.max_step_linear)
        ang = _cap(ang, self.cfg.max_step_angular)
        delta = np.concatenate([lin, ang]) if enabled else np.zeros(6)
        return Command(delta, self.gripper_open, mark, end, enabled)


def _cap(v: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v if n <= limit else v * (limit / n)


def apply(target: np.ndarray, delta: np.ndarray, cfg: TeleopConfig) -> np.ndarray:
    """The next TCP target: translate in the base frame, rotate by the rpy delta about the base
    axes (at the TCP), and clip the position to the workspace box."""
    out = np.array(target, float)
    out[:3, 3] = np.clip(out[:3, 3] + delta[:3], cfg.workspace_min, cfg.workspace_max)
    out[:3, :3] = kin.rpy_matrix(*delta[3:]) @ out[:3, :3]
    return out
