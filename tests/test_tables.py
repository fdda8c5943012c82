"""The tables the package builds at import (robots, gaits, surfaces, ids), through the helpers
and checks that build them, called here at test time."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import registry

import so3loco.envs  # noqa: F401
from so3loco.controller import GAITS, ROBOTS, Gait, Robot, Surface, floor_to_wall
from so3loco.controller.planner.gaits import _g
from so3loco.controller.robots import _box_inertia, _ring
from so3loco.envs import register_robot, unregister_robot
from so3loco.envs.registry import EPISODE_STEPS, register_id


def test_box_inertia_is_the_solid_box_formula():
    m, lx, ly, lz = 12.0, 0.3, 0.2, 0.4
    Ixx, Iyy, Izz = _box_inertia(m, lx, ly, lz)
    assert Ixx == pytest.approx(m * (ly**2 + lz**2) / 12, rel=1e-15)
    assert Iyy == pytest.approx(m * (lx**2 + lz**2) / 12, rel=1e-15)
    assert Izz == pytest.approx(m * (lx**2 + ly**2) / 12, rel=1e-15)
    assert _box_inertia(2.0, 1.0, 2.0, 3.0) == pytest.approx((13 / 6, 10 / 6, 5 / 6), rel=1e-15)


@pytest.mark.parametrize("n, phase", [(3, 0.0), (5, 0.3)])
def test_ring_puts_n_hips_evenly_on_a_circle_in_the_body_plane(n, phase):
    hips = np.array(_ring(0.2, n, phase))
    assert hips.shape == (n, 3)
    np.testing.assert_array_equal(hips[:, 2], 0.0)
    angles = phase + 2 * np.pi * np.arange(n) / n
    np.testing.assert_allclose(hips[:, 0], 0.2 * np.cos(angles), rtol=0, atol=1e-12)
    np.testing.assert_allclose(hips[:, 1], 0.2 * np.sin(angles), rtol=0, atol=1e-12)
    # rounded to 1e-12 m, so a hip on an axis is exactly on it
    assert _ring(1.0, 4)[1] == (0.0, 1.0, 0.0) and _ring(1.0, 4)[2] == (-1.0, 0.0, 0.0)
    assert _ring(1.0, 4, math.pi / 2)[1] == (-1.0, 0.0, 0.0)


def test_a_robot_with_a_zero_inertia_is_refused():
    good = ROBOTS["monopod"]
    fields = dict(
        name="flat",
        mass=good.mass,
        hips=good.hips,
        leg_names=good.leg_names,
        leg_length=good.leg_length,
        nominal_height=good.nominal_height,
        body_size=good.body_size,
    )
    assert Robot(inertia=(1e-6, 1.0, 1.0), **fields).inertia[0] == 1e-6
    with pytest.raises(ValueError, match="inertia must be positive"):
        Robot(inertia=(0.0, 1.0, 1.0), **fields)


def test_the_gait_helper_keeps_every_field():
    g = _g("gallop", 0.12, 0.18, 0.0, 0.1, 0.5, 0.6, ref="zero")
    assert g == Gait("gallop", 0.12, 0.18, (0.0, 0.1, 0.5, 0.6), "zero")
    assert g.t_stance == 0.12 and g.t_swing == 0.18 and g.force_reference == "zero"
    assert GAITS["quadruped"]["trot"] == Gait("trot", 0.1, 0.2, (0.0, 0.5, 0.5, 0.0), "weight")


def test_a_surface_must_be_an_orthonormal_frame_and_keeps_it():
    c, s = math.cos(0.3), math.sin(0.3)
    rot = ((c, 0.0, s), (0.0, 1.0, 0.0), (-s, 0.0, c))
    surface = Surface("tilted", (0.0, 0.0, 0.0), rot)
    np.testing.assert_array_equal(surface.frame, np.array(rot))
    np.testing.assert_array_equal(surface.normal, np.array(rot)[:, 2])
    for bad in (((2.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0)), ((1.0, 0, 0), (0, 1.0, 0))):
        with pytest.raises(ValueError, match="orthonormal"):
            Surface("bad", (0.0, 0.0, 0.0), bad)


def test_register_id_takes_the_episode_length_from_the_fidelity_or_the_maneuver():
    made = {
        "so3loco/TestTablesManeuverSRB-v0": (
            dict(robot="quadruped", surface="ground", fidelity="srb", maneuver="backflip"),
            100,  # the back-flip's 2.5 s
        ),
        "so3loco/TestTablesClimbSRB-v0": (
            dict(robot="quadruped", surface="ground", fidelity="srb", maneuver="floor_to_wall"),
            round(floor_to_wall().episode_time / 0.025),
        ),
        "so3loco/TestTablesArticulated-v0": (
            dict(robot="quadruped", surface="ground", fidelity="articulated"),
            EPISODE_STEPS["articulated"],
        ),
    }
    try:
        for env_id, (kwargs, steps) in made.items():
            register_id(env_id, kwargs)
            spec = gym.spec(env_id)
            assert spec.max_episode_steps == steps and spec.kwargs == dict(kwargs, env_id=env_id)
    finally:
        for env_id in made:
            registry.pop(env_id, None)
    assert 100 != EPISODE_STEPS["srb"] and floor_to_wall().episode_time > 2.5


def test_register_robot_makes_a_ground_id_of_each_fidelity():
    base = ROBOTS["quadruped"]
    robot = Robot(
        name="table_quad",
        mass=base.mass,
        inertia=base.inertia,
        hips=base.hips,
        leg_names=base.leg_names,
        leg_length=base.leg_length,
        nominal_height=base.nominal_height,
        body_size=base.body_size,
    )
    ids = register_robot(robot, [GAITS["quadruped"]["trot"]], ((0.0, 1.0), (0.0, 0.0), (0.0, 0.0)))
    try:
        assert ids == ("so3loco/TableQuadSRB-v0", "so3loco/TableQuad-v0")
        for env_id, fidelity in zip(ids, ("srb", "articulated"), strict=True):
            spec = gym.spec(env_id)
            assert spec.kwargs == dict(
                robot="table_quad", surface="ground", fidelity=fidelity, env_id=env_id
            )
            assert spec.max_episode_steps == EPISODE_STEPS[fidelity]
    finally:
        unregister_robot("table_quad")
