"""The pictures in docs/teleop.md: the controller mapping and the simulator's four camera views.

    .venv/bin/python -m teleop.figures docs/img
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

from teleop.robot import CAMERAS
from teleop.sim import SimFranka


def controller_png(path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, FancyBboxPatch

    fig, ax = plt.subplots(figsize=(9, 5))
    ax.add_patch(FancyBboxPatch((1, 1.2), 8, 3.2, boxstyle="round,pad=0.4,rounding_size=1.2", fc="#e8e8ec", ec="#555"))
    parts = [  # (x, y, r, label, colour, label x, label y)
        (2.6, 3.4, 0.55, "left stick\nfwd/back: +x/-x\nleft/right: +y/-y", "#8da0cb", 1.2, 1.6),
        (6.2, 2.3, 0.55, "right stick\nleft/right: roll +/-\nfwd/back: pitch +/-", "#8da0cb", 4.6, 0.9),
        (7.5, 3.9, 0.22, "Y (unused)", "#f0c419", 7.2, 4.45), (7.95, 3.45, 0.22, "B: end episode", "#e5533d", 8.6, 3.6),
        (7.05, 3.45, 0.22, "X: sub-task mark", "#3d7be5", 5.3, 3.9), (7.5, 3.0, 0.22, "A: gripper toggle", "#3db35a", 8.0, 2.2),
        (4.4, 3.5, 0.16, "Back\n(deadman, optional)", "#999", 3.9, 2.2),
    ]
    for x, y, r, label, c, tx, ty in parts:
        ax.add_patch(Circle((x, y), r, fc=c, ec="#333"))
        ax.annotate(label, (x, y), xytext=(tx, ty), fontsize=8, arrowprops={"arrowstyle": "-", "color": "#666"})
    for x, label in ((2.3, "LB: yaw +   LT: z down"), (7.4, "RB: yaw -   RT: z up")):
        ax.add_patch(FancyBboxPatch((x - 0.8, 4.75), 1.6, 0.3, boxstyle="round,pad=0.05", fc="#bbb", ec="#333"))
        ax.text(x, 5.35, label, ha="center", fontsize=9)
    ax.text(5, 0.3, "velocities on the TCP (base frame); x forward, y left, z up; A toggles on the press edge",
            ha="center", fontsize=8, color="#444")
    ax.set_xlim(0, 10)
    ax.set_ylim(0, 6)
    ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def cameras_png(path: Path) -> Path:
    sim = SimFranka()
    target = sim.read_state().ee_pose.copy()
    target[:3, 3] += [0.15, -0.08, -0.3]
    sim.send(target, gripper_open=True)
    for _ in range(30):
        sim.advance(0.05)
    tiles = []
    for cam in CAMERAS:
        img = sim.render(cam).copy()
        cv2.putText(img, cam, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (20, 20, 20), 1, cv2.LINE_AA)
        tiles.append(img)
    sheet = np.concatenate([np.concatenate(tiles[:2], 1), np.concatenate(tiles[2:], 1)], 0)
    cv2.imwrite(str(path), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    return path


if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/img")
    out.mkdir(parents=True, exist_ok=True)
    print(controller_png(out / "xbox-mapping.png"), cameras_png(out / "sim-cameras.png"))
