"""The Xbox mapping and the simulated FR3: every control, limit and edge; kinematics; rendering."""

from __future__ import annotations

import numpy as np
import pytest

from teleop import kinematics as kin
from teleop.mapping import TeleopConfig, XboxMapper, apply
from teleop.profiles import PROFILES
from teleop.sim import SimFranka

DT = 0.05
# control -> (delta index, sign) under the paper's mapping
EXPECT = {"left_y": (0, +1), "left_x": (1, +1), "right_trigger": (2, +1), "left_trigger": (2, -1),
          "right_x": (3, +1), "right_y": (4, +1), "lb": (5, +1), "rb": (5, -1)}


def _step(mapper: XboxMapper, profile: str, **controls):
    axes, buttons = PROFILES[profile].encode(controls)
    return mapper.step(axes, buttons, DT)


@pytest.mark.parametrize("profile", ["sdl", "xpad"])
@pytest.mark.parametrize("control", sorted(EXPECT))
def test_every_control_moves_its_axis_with_its_sign(profile, control):
    cfg = TeleopConfig(profile=profile)
    cmd = _step(XboxMapper(cfg), profile, **{control: 1.0})
    i, sign = EXPECT[control]
    assert np.sign(cmd.delta[i]) == sign and np.count_nonzero(cmd.delta) == 1
    if control in ("lb", "rb", "right_x", "right_y"):
        assert abs(cmd.delta[i]) == pytest.approx(cfg.max_angular_speed * DT)
    else:
        assert abs(cmd.delta[i]) == pytest.approx(cfg.max_linear_speed * DT)


def test_triggers_at_rest_do_not_move_under_either_driver():
    for profile in ("sdl", "xpad"):
        axes, buttons = PROFILES[profile].encode({})
        assert PROFILES[profile].trigger_rest == axes[PROFILES[profile].axes["left_trigger"]]
        assert not XboxMapper(TeleopConfig(profile=profile)).step(axes, buttons, DT).delta.any()


def test_deadzone_rescales_and_speed_and_step_limits_hold():
    cfg = TeleopConfig(deadzone=0.1)
    assert not _step(XboxMapper(cfg), "sdl", left_y=0.09).delta.any()
    small = _step(XboxMapper(cfg), "sdl", left_y=0.55).delta[0]
    assert small == pytest.approx(0.5 * cfg.max_linear_speed * DT)  # (0.55 - 0.1) / 0.9 = 0.5
    capped = TeleopConfig(max_step_linear=0.004, max_step_angular=0.01)
    d = _step(XboxMapper(capped), "sdl", left_y=1.0, left_x=1.0, right_trigger=1.0, right_x=1.0, lb=1.0).delta
    assert np.linalg.norm(d[:3]) == pytest.approx(0.004) and np.linalg.norm(d[3:]) == pytest.approx(0.01)


def test_workspace_box_clips_the_target():
    cfg = TeleopConfig()
    target = kin.fk(kin.Q_READY)
    for _ in range(200):
        target = apply(target, np.array([0.01, 0.01, -0.01, 0, 0, 0]), cfg)
    assert np.allclose(target[:3, 3], [cfg.workspace_max[0], cfg.workspace_max[1], cfg.workspace_min[2]])


def test_a_toggles_once_per_press_and_x_b_fire_on_the_edge():
    m = XboxMapper(TeleopConfig())
    states = [_step(m, "sdl", a=1.0).gripper_open for _ in range(10)]  # held for 10 steps
    assert states == [False] * 10
    assert _step(m, "sdl").gripper_open is False  # released
    assert _step(m, "sdl", a=1.0).gripper_open is True  # pressed again
    marks = [_step(m, "sdl", x=1.0).subtask_mark for _ in range(5)]
    assert marks == [True, False, False, False, False]
    assert _step(m, "sdl").end_episode is False and _step(m, "sdl", b=1.0).end_episode is True


def test_deadman_gates_motion():
    m = XboxMapper(TeleopConfig(deadman="back"))
    assert not _step(m, "sdl", left_y=1.0).delta.any()
    assert _step(m, "sdl", left_y=1.0, back=1.0).delta[0] > 0


def test_fk_matches_the_fr3_reference_poses():
    assert np.allclose(kin.fk(np.zeros(7), "flange")[:3, 3], [0.088, 0.0, 0.926])  # straight up: sum of the DH
    ready = kin.fk(kin.Q_READY)
    assert np.allclose(ready[:3, 3], [0.3069, 0.0, 0.4869], atol=5e-4)  # Franka's documented ready pose
    assert np.allclose(ready[:3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-9)  # gripper pointing down


def test_jacobian_matches_finite_differences_and_ik_reduces_the_error():
    rng = np.random.default_rng(0)
    q = kin.Q_READY + rng.normal(0, 0.2, 7)
    j = kin.jacobian(q)
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = 1e-6
        num = kin.pose_error(kin.fk(q + dq), kin.fk(q)) / 1e-6
        assert np.allclose(j[:, i], num, atol=1e-4)
    for _ in range(5):
        target = kin.fk(kin.Q_READY + rng.normal(0, 0.3, 7))
        q = kin.Q_READY.copy()
        errors = []
        for _ in range(8):
            errors.append(np.linalg.norm(kin.pose_error(target, kin.fk(q))))
            q = kin.ik_step(q, target)
            assert (q >= kin.Q_MIN).all() and (q <= kin.Q_MAX).all()
        assert errors[-1] < 0.2 * errors[0]


def test_rendered_images_change_where_the_gripper_moves():
    sim = SimFranka()
    before = sim.render("right").astype(int)
    p0 = sim.read_state().ee_pose[:3, 3]
    target = sim.read_state().ee_pose.copy()
    target[:3, 3] += [0.0, 0.12, -0.1]
    sim.send(target, gripper_open=False)
    for _ in range(20):
        sim.advance(0.05)
    p1 = sim.read_state().ee_pose[:3, 3]
    assert np.linalg.norm(p1 - p0) > 0.1 and sim.read_state().gripper_width < 0.01
    after = sim.render("right").astype(int)
    changed = np.abs(after - before).sum(-1) > 30
    assert changed.mean() > 0.002
    ext = sim._extrinsics("right")
    uv, _ = sim._project(ext, np.stack([p0, p1]))
    ys, xs = np.nonzero(changed)
    # changes sit around the gripper's old and new image positions (the arm above them moves too)
    near = (np.abs(xs[:, None] - uv[None, :, 0]) < 90).any(1)
    assert near.mean() > 0.9
    for cam in ("left", "top", "wrist"):
        assert sim.render(cam).shape == (240, 320, 3)


def test_control_loop_at_50hz_records_proprio_at_20hz_with_timing(tmp_path):
    import json

    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    from lola_data.errors import LolaDataError
    from teleop.inputs import ScriptedInput
    from teleop.recorder import Rates, record

    out = tmp_path / "e.mcap"
    steps = [{"seconds": 2.0, "left_y": 0.5}]
    r = record(SimFranka(height=48, width=64), ScriptedInput(steps=steps), out, "go", seconds=2.0, start_ns=10**18)
    stamps: dict = {}
    with AnyReader([out]) as reader:
        for conn, t, _ in reader.messages():
            stamps.setdefault(conn.topic, []).append(t)
    assert len(stamps["/joy"]) == len(stamps["/teleop/command"]) == r["control_steps"] == 100
    assert len(stamps["/franka/joint_states"]) == r["record_steps"] == 40
    assert set(np.diff(stamps["/joy"])) == {20_000_000} and set(np.diff(stamps["/franka/joint_states"])) == {50_000_000}
    for cam in ("right", "left", "top", "wrist"):  # synchronized video at the record rate, as the paper's
        assert stamps[f"/cameras/{cam}/image_raw/compressed"] == stamps["/franka/joint_states"]
    with open(out, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    timing = json.loads(meta["timing"]["timing"])
    assert timing == r["timing"] and timing["clock"] == "robot"
    assert timing["control"]["achieved_hz"] == 50.0 and timing["record"]["achieved_hz"] == 20.0
    assert timing["control"]["iterations"] == 100 and timing["record"]["iterations"] == 40
    assert timing["control_step_compute"]["max_ms"] > 0
    assert meta["episode"]["control_rate_hz"] == "50.0" and meta["episode"]["proprio_rate_hz"] == "20.0"
    with pytest.raises(LolaDataError, match="control rate 60.0 Hz: must be above 0 and at most 50 Hz"):
        record(SimFranka(), ScriptedInput(steps=steps), tmp_path / "x.mcap", "go", rates=Rates(control=60.0))


def test_loop_stats_from_iteration_times():
    from teleop.timing import compute_stats, loop_stats

    t = [0.0, 0.02, 0.041, 0.06, 0.08]  # one period 1 ms late, the next 1 ms early
    s = loop_stats(t, 50.0)
    assert s["achieved_hz"] == 50.0 and s["iterations"] == 5 and abs(s["jitter_ms_max"] - 1.0) < 1e-6
    assert abs(s["jitter_ms_std"] - np.std([20, 21, 19, 20])) < 1e-3
    assert loop_stats([1.0], 50.0)["achieved_hz"] is None
    c = compute_stats([0.001, 0.003, 0.025], 0.02)
    assert c["overruns"] == 1 and c["max_ms"] == 25.0 and c["p50_ms"] == 3.0


def test_realtime_recording_runs_the_cameras_on_their_own_thread(tmp_path):
    """Structure only (no timing asserted): the wall clock, every control step, camera frames
    written by the camera thread into a readable file."""
    from rosbags.highlevel import AnyReader

    from teleop.inputs import ScriptedInput
    from teleop.recorder import record

    out = tmp_path / "rt.mcap"
    r = record(SimFranka(height=48, width=64), ScriptedInput(steps=[{"seconds": 0.5, "left_y": 0.5}]), out, "go",
               seconds=0.5, start_ns=10**18, realtime=True)
    assert r["timing"]["clock"] == "wall" and r["control_steps"] == r["timing"]["control"]["iterations"] == 25
    with AnyReader([out]) as reader:
        cams = [t for c, t, _ in reader.messages() if c.topic == "/cameras/top/image_raw/compressed"]
    assert len(cams) == r["camera_frames"] > 0 and all(10**18 <= t < 10**18 + 2 * 10**9 for t in cams)
