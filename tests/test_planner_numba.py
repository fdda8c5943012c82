"""The compiled planner against the numpy planner, its reference."""

import copy

import gymnasium as gym
import numpy as np
import pytest

import so3loco.envs  # noqa: F401
from so3loco.controller import GAITS, WALL_GAITS, floor_to_wall, planner_numba
from so3loco.controller import reference as numpy_planner
from so3loco.controller.terrain import FloorWall
from so3loco.envs.terrains import make_terrain

# every SRB robot with each of its walking gaits, the wall, turning and pushed
CASES = [
    (f"so3loco/{robot.capitalize()}SRB-v0", dict(gait=g), hip)
    for robot in ("monopod", "biped", "tripod", "quadruped", "quintaped")
    for g in GAITS[robot]
    for hip in ("commanded", "measured")
    if GAITS[robot][g].t_swing > 0
] + [
    ("so3loco/QuadrupedWallSRB-v0", dict(gait=g), "commanded")
    for g in WALL_GAITS
] + [
    ("so3loco/QuadrupedSRB-v0", dict(command=(1.0, 0.2, 1.5), push_force=(0.0, 100.0)), hip)
    for hip in ("commanded", "measured")
]  # fmt: skip


def _states(env_id, kwargs, hip, steps=40):
    """The planner's arguments at each step of a closed loop (numpy planner, NMPC)."""
    env = gym.make(env_id, action_mode="residual", foothold_hip=hip, planner="numpy", **kwargs)
    env.reset(seed=3)
    u = env.unwrapped
    for _ in range(steps):
        env.step(np.zeros(env.action_space.shape, np.float32))
        yield (
            u._robot, u._gait, u._surface, u._clock, u._state, u._feet, u._anchor,
            u._command, u._config.horizon, u._dt, u._fidelity.max_step, hip, None,
            u._plan_terrain,
        )  # fmt: skip


def _assert_same_problem(a, b, atol=1e-12):
    np.testing.assert_array_equal(a.contact, b.contact)
    for name in ("lever", "footholds"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=atol)
    for name in ("R", "w", "p", "v"):
        np.testing.assert_allclose(
            getattr(a.reference, name), getattr(b.reference, name), rtol=0, atol=atol
        )
    assert a.limits.key() == b.limits.key()
    np.testing.assert_array_equal(a.surface_frame, b.surface_frame)


@pytest.mark.parametrize("env_id, kwargs, hip", CASES)
def test_the_compiled_plan_is_the_numpy_plan(env_id, kwargs, hip):
    steps = 0
    for args in _states(env_id, kwargs, hip):
        _assert_same_problem(planner_numba.plan(*args), numpy_planner.plan(*args))
        robot, gait, surface, t, state, feet, anchor, command = args[:8]
        legs = np.arange(robot.n_legs)
        lead = np.linspace(0.0, 0.2, robot.n_legs)
        kw = dict(hip_velocity=hip, max_step=args[10], terrain=args[13])
        got = planner_numba.touchdown_footholds(
            robot, surface, state, anchor, command, gait.t_stance, legs, lead, **kw
        )
        want = numpy_planner.touchdown_footholds(
            robot, surface, state, anchor, command, gait.t_stance, legs, lead, **kw
        )
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        ours, theirs = copy.deepcopy(anchor), copy.deepcopy(anchor)
        planner_numba.advance_anchor(ours, surface, command, 0.025)
        numpy_planner.advance_anchor(theirs, surface, command, 0.025)
        np.testing.assert_allclose(ours.p, theirs.p, rtol=0, atol=1e-12)
        assert ours.yaw == theirs.yaw
        assert np.array_equal(ours.p, anchor.p) == (command.vx == command.vy == 0.0)
        for cap in (0.0, 0.05, 0.3, 10.0):  # capped hard, a little, and not at all
            ours, theirs = copy.deepcopy(anchor), copy.deepcopy(anchor)
            body = state.p + np.array([0.2, -0.1, 0.05])
            planner_numba.follow_anchor(ours, surface, body, cap)
            numpy_planner.follow_anchor(theirs, surface, body, cap)
            np.testing.assert_allclose(ours.p, theirs.p, rtol=0, atol=1e-12)
        steps += 1
    assert steps == 40


def test_everything_off_the_plane_is_the_numpy_planner_s():
    args = list(next(_states("so3loco/QuadrupedSRB-v0", {}, "commanded")))
    stairs = make_terrain("stairs", 5, np.random.default_rng(0))
    for terrain in (stairs, FloorWall(1.0)):
        args[13] = terrain
        assert not planner_numba.compiles(terrain)
        _assert_same_problem(planner_numba.plan(*args), numpy_planner.plan(*args), atol=0.0)
    args[13] = None
    m = floor_to_wall()
    ref = numpy_planner.Reference(*m.reference(np.eye(3), np.zeros(3), 0.025 * np.arange(13)))
    args[12] = ref
    assert not planner_numba.compiles(None, ref)
    _assert_same_problem(planner_numba.plan(*args), numpy_planner.plan(*args), atol=0.0)
    args[12] = None
    args[11] = "sideways"
    with pytest.raises(ValueError, match="hip_velocity"):
        planner_numba.plan(*args)


def test_a_closed_loop_on_the_compiled_planner_stays_with_the_numpy_one_s():
    forces = {}
    for planner in ("compiled", "numpy"):
        env = gym.make("so3loco/QuadrupedSRB-v0", action_mode="residual", planner=planner,
                       command=(1.5, 0.0, 0.5), push_force=(0.0, 100.0))  # fmt: skip
        env.reset(seed=11)
        forces[planner] = [
            env.step(np.zeros(12, np.float32))[4]["forces"].copy() for _ in range(80)
        ]
    np.testing.assert_allclose(forces["compiled"], forces["numpy"], rtol=0, atol=1e-6)
    with pytest.raises(ValueError, match="planner"):
        gym.make("so3loco/QuadrupedSRB-v0", planner="fast")


def test_bench_env_times_the_compiled_step_beside_its_references():
    from so3loco.train.bench import bench_env, format_bench_env

    for env_id, route in (("QuadrupedSRB-v0", "numpy planner"),
                          ("Quadruped-v0", "numpy planner, Python leg loop")):  # fmt: skip
        r = bench_env(env_id, steps=12, repeats=2, speed=1.0)
        assert r["reference_route"] == route and r["steps"] == 12
        for key in ("nmpc_ms_per_step", "zero_action_ms_per_step", "nmpc_reference_ms_per_step"):
            assert 0.0 < r[key] < 1e3
        assert route in format_bench_env(r)
        # the machine's speed, before and after, printed with the figures
        assert len(r["machine_spin_s"]) == 2 and all(0.0 < s < 60.0 for s in r["machine_spin_s"])
        assert f"{r['machine_spin_s'][0]:.3f} s" in format_bench_env(r)
    assert "zero_action_mj_step_ms_per_step" in bench_env("QuadrupedSRB-v0", steps=4, repeats=2)


def test_the_speed_probe_times_its_loop():
    from so3loco.train.machine import spin_seconds

    short, long = spin_seconds(100_000), spin_seconds(2_000_000)
    assert 0.0 < short < long


@pytest.mark.parametrize("env_id", ["so3loco/QuadrupedSRB-v0", "so3loco/QuadrupedWallSRB-v0"])
def test_the_compiled_tracking_is_the_numpy_one(env_id):
    from so3loco.controller import Command, so3

    u = gym.make(env_id).unwrapped
    rng = np.random.default_rng(5)
    for _ in range(30):
        yaw = rng.uniform(-4.0, 4.0)
        command = Command(*rng.uniform(-1.5, 1.5, size=3))
        R = so3.exp(rng.normal(size=3))
        ours = planner_numba.tracking(u._surface, yaw, command, R)
        theirs = numpy_planner.tracking(u._surface, yaw, command, R)
        for a, b in zip(ours, theirs, strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
