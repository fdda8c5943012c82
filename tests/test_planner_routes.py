"""The planner's two compositions of its kernels: on a plane following a command, one
compiled call; over a terrain or for a maneuver, the kernels from Python with the terrain's
answers between them. A flat terrain of a subclass takes the second route, so the two are
held to each other on every robot and gait; the anchor and the tracking against closed forms
written here."""

import copy
import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import so3loco.envs  # noqa: F401
from so3loco.controller import GAITS, WALL_GAITS
from so3loco.controller.planner import reference as planner
from so3loco.controller.terrain import FlatTerrain


class AskedFlat(FlatTerrain):
    """The flat terrain, asked as any terrain is (the planner's Python route)."""


# every SRB robot with each of its walking gaits, the wall, turning and pushed
CASES = (
    [
        (f"so3loco/{robot.capitalize()}SRB-v0", dict(gait=g), hip)
        for robot in ("monopod", "biped", "tripod", "quadruped", "quintaped")
        for g in GAITS[robot]
        for hip in ("commanded", "measured")
        if GAITS[robot][g].t_swing > 0
    ]
    + [("so3loco/QuadrupedWallSRB-v0", dict(gait=g), "commanded") for g in WALL_GAITS]
    + [
        (
            "so3loco/QuadrupedSRB-v0",
            dict(command=(1.0, 0.2, 1.5), yaw_rate_range=(-1.5, 1.5), push_force=(0.0, 100.0)),
            hip,
        )
        for hip in ("commanded", "measured")
    ]
)


def _states(env_id, kwargs, hip, steps=40):
    """The planner's arguments at each step of a closed loop with the NMPC: the loop's
    ``PlanSpec``, then the clock, state, feet, anchor and command."""
    env = gym.make(env_id, action_mode="residual", foothold_hip=hip, **kwargs)
    env.reset(seed=3)
    u = env.unwrapped
    for _ in range(steps):
        env.step(np.zeros(env.action_space.shape, np.float32))
        loop = u.loop
        assert loop.plan_spec.foothold_hip == hip
        yield (loop.plan_spec, loop.clock, loop.state, loop.feet, loop.anchor, loop.command)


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
def test_the_plane_s_compiled_plan_is_the_kernels_composed_in_python(env_id, kwargs, hip):
    steps = 0
    for args in _states(env_id, kwargs, hip):
        spec, t, state, feet, anchor, command = args
        assert spec.terrain is None or type(spec.terrain) is FlatTerrain
        plane = planner.plan(*args)
        asked = dataclasses.replace(spec, terrain=AskedFlat(spec.surface))
        _assert_same_problem(plane, planner.plan(asked, *args[1:]))
        robot, gait, surface = spec.robot, spec.gait, spec.surface
        legs, lead = np.arange(robot.n_legs), np.linspace(0.0, 0.2, robot.n_legs)
        feet = [
            planner.touchdown_footholds(
                robot,
                surface,
                state,
                anchor,
                command,
                gait.t_stance,
                legs,
                lead,
                hip,
                spec.max_step,
                None,
                terrain,
            )
            for terrain in (None, AskedFlat(surface))
        ]
        np.testing.assert_allclose(feet[0], feet[1], rtol=0, atol=1e-12)
        steps += 1
    assert steps == 40


def _advance_oracle(p, yaw, command, surface, dt):
    """The exact arc, integrated here by a fine midpoint sum, then the height."""
    ts = (np.arange(2000) + 0.5) * dt / 2000
    psi = yaw + command.yaw_rate * ts
    local = np.stack(
        [
            np.cos(psi) * command.vx - np.sin(psi) * command.vy,
            np.sin(psi) * command.vx + np.cos(psi) * command.vy,
            np.zeros_like(ts),
        ],
        axis=-1,
    )
    p = p + surface.frame @ local.sum(axis=0) * (dt / 2000)
    return p + (command.height - surface.height(p)) * surface.normal


def test_the_anchor_moves_along_the_arc_and_follows_within_its_cap():
    turn = dict(command=(1.0, 0.3, 1.5), yaw_rate_range=(-1.5, 1.5))
    for args in _states("so3loco/QuadrupedSRB-v0", turn, "commanded", steps=10):
        surface, state, anchor, command = args[0].surface, args[2], args[4], args[5]
        moved = copy.deepcopy(anchor)
        moved.advance(surface, command, 0.025)
        want = _advance_oracle(anchor.p, anchor.yaw, command, surface, 0.025)
        np.testing.assert_allclose(moved.p, want, rtol=0, atol=1e-9)
        assert moved.yaw == anchor.yaw + 0.025 * command.yaw_rate
        body = state.p + np.array([0.2, -0.1, 0.05])
        for cap in (0.0, 0.05, 0.3, 10.0):  # capped hard, a little, and not at all
            held = copy.deepcopy(anchor)
            held.follow(surface, body, cap)
            d = held.p - body
            tangential = d - (d @ surface.normal) * surface.normal
            before = anchor.p - body
            before_t = before - (before @ surface.normal) * surface.normal
            dist = np.linalg.norm(before_t)
            np.testing.assert_allclose(np.linalg.norm(tangential), min(dist, cap), atol=1e-12)
            np.testing.assert_allclose(d @ surface.normal, before @ surface.normal, atol=1e-12)


def test_off_the_plane_and_bad_input():
    from so3loco.controller import floor_to_wall
    from so3loco.controller.terrain import FloorWall
    from so3loco.envs.task.terrains import make_terrain

    spec, *rest = next(_states("so3loco/QuadrupedSRB-v0", {}, "commanded"))
    flat = planner.plan(spec, *rest)
    for terrain in (make_terrain("stairs", 5, np.random.default_rng(0)), FloorWall(1.0)):
        other = planner.plan(dataclasses.replace(spec, terrain=terrain), *rest)
        assert other.contact.shape == flat.contact.shape and np.all(np.isfinite(other.lever))
    m = floor_to_wall()
    ref = planner.Reference(*m.reference(np.eye(3), np.zeros(3), 0.025 * np.arange(13)))
    assert (
        planner.plan(dataclasses.replace(spec, terrain=None), *rest, reference=ref).reference is ref
    )
    with pytest.raises(ValueError, match="foothold_hip"):
        dataclasses.replace(spec, foothold_hip="sideways")
    for bad, said in (
        (dict(horizon=0), "horizon"),
        (dict(dt=-0.025), "dt"),
        (dict(max_step=float("nan")), "max_step"),
    ):
        with pytest.raises(ValueError, match=said):
            dataclasses.replace(spec, **bad)
    with pytest.raises(TypeError, match=r"unexpected keyword arguments \['planner'\]"):
        gym.make("so3loco/QuadrupedSRB-v0", planner="compiled")  # one planner: no argument


def test_bench_env_times_the_compiled_step_beside_its_references():
    from so3loco.train.bench import bench_env, format_bench_env

    for env_id, key in (
        ("QuadrupedSRB-v0", "zero_action_mj_step_ms_per_step"),
        ("Quadruped-v0", "nmpc_python_loop_ms_per_step"),
    ):
        r = bench_env(env_id, steps=12, repeats=2, speed=1.0)
        assert r["steps"] == 12
        for name in ("nmpc_ms_per_step", "zero_action_ms_per_step", key):
            assert 0.0 < r[name] < 1e3
        assert f"{r[key]:.2f} ms" in format_bench_env(r)
        # the machine's speed, before and after, printed with the figures
        assert len(r["machine_spin_s"]) == 2 and all(0.0 < s < 60.0 for s in r["machine_spin_s"])
        assert f"{r['machine_spin_s'][0]:.3f} s" in format_bench_env(r)


def test_the_speed_probe_times_its_loop():
    from so3loco.train.machine import spin_seconds

    short, long = spin_seconds(100_000), spin_seconds(2_000_000)
    assert 0.0 < short < long


@pytest.mark.parametrize("env_id", ["so3loco/QuadrupedSRB-v0", "so3loco/QuadrupedWallSRB-v0"])
def test_tracking_is_the_heading_its_velocity_and_scipy_s_log(env_id):
    from scipy.spatial.transform import Rotation

    from so3loco.controller import Command, so3

    surface = gym.make(env_id).unwrapped.surface
    rng = np.random.default_rng(5)
    for _ in range(30):
        yaw = rng.uniform(-4.0, 4.0)
        command = Command(*rng.uniform(-1.5, 1.5, size=3))
        R = so3.exp(rng.normal(size=3))
        R_d, v_d, err = planner.tracking(surface, yaw, command, R)
        Rz = Rotation.from_euler("z", yaw).as_matrix()
        np.testing.assert_allclose(R_d, surface.frame @ Rz, rtol=0, atol=1e-12)
        np.testing.assert_allclose(v_d, R_d @ [command.vx, command.vy, 0.0], atol=1e-12)
        want = Rotation.from_matrix(R_d.T @ R).as_rotvec()
        np.testing.assert_allclose(err, want, rtol=0, atol=1e-9)
