"""Xbox controller index layouts as data: the same pad reads differently under different drivers.

`sdl` is ROS 2 joy's game_controller_node (and pygame's SDL game-controller API): stable indices,
axes negated so stick forward/left are positive, triggers resting at 0 and reaching -1 pressed.
`xpad` is ROS 2 joy_node on the Linux xpad driver (the MoveIt Servo demo's layout): triggers rest
at +1 and reach -1 pressed. Logical controls: sticks in [-1, 1] (forward and left positive),
triggers in [0, 1] (1 = fully pressed), buttons 0/1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STICKS = ("left_x", "left_y", "right_x", "right_y")
TRIGGERS = ("left_trigger", "right_trigger")
BUTTONS = ("a", "b", "x", "y", "lb", "rb", "back", "start")


@dataclass(frozen=True)
class Profile:
    name: str
    axes: dict[str, int]  # logical stick/trigger -> raw axis index
    buttons: dict[str, int]  # logical button -> raw button index
    n_axes: int
    n_buttons: int
    trigger_rest: float  # raw value of a released trigger
    trigger_pressed: float  # raw value of a fully pressed trigger

    def decode(self, axes: np.ndarray, buttons: np.ndarray) -> dict[str, float]:
        """Raw Joy arrays -> logical controls."""
        out = {k: float(axes[self.axes[k]]) for k in STICKS}
        for k in TRIGGERS:
            raw = float(axes[self.axes[k]])
            out[k] = float(np.clip((raw - self.trigger_rest) / (self.trigger_pressed - self.trigger_rest), 0, 1))
        out.update({k: float(buttons[self.buttons[k]] > 0) for k in BUTTONS})
        return out

    def encode(self, controls: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
        """Logical controls -> the raw Joy arrays this driver would publish (scripted input, tests)."""
        axes = np.zeros(self.n_axes, np.float32)
        buttons = np.zeros(self.n_buttons, np.int32)
        for k in STICKS:
            axes[self.axes[k]] = controls.get(k, 0.0)
        for k in TRIGGERS:
            axes[self.axes[k]] = self.trigger_rest + controls.get(k, 0.0) * (self.trigger_pressed - self.trigger_rest)
        for k in BUTTONS:
            buttons[self.buttons[k]] = int(controls.get(k, 0) > 0)
        return axes, buttons


PROFILES = {
    "sdl": Profile("sdl", axes={"left_x": 0, "left_y": 1, "right_x": 2, "right_y": 3, "left_trigger": 4,
                                "right_trigger": 5},
                   buttons={"a": 0, "b": 1, "x": 2, "y": 3, "back": 4, "start": 6, "lb": 9, "rb": 10},
                   n_axes=6, n_buttons=16, trigger_rest=0.0, trigger_pressed=-1.0),
    "xpad": Profile("xpad", axes={"left_x": 0, "left_y": 1, "left_trigger": 2, "right_x": 3, "right_y": 4,
                                  "right_trigger": 5},
                    buttons={"a": 0, "b": 1, "x": 2, "y": 3, "lb": 4, "rb": 5, "back": 6, "start": 7},
                    n_axes=8, n_buttons=11, trigger_rest=1.0, trigger_pressed=-1.0),
}
