"""Adding a robot through the public API only: a hexapod, as the README's "Add a robot"."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import so3loco.envs  # noqa: F401
from so3loco.controller import ROBOTS, Gait, Robot
from so3loco.envs import env_ids, register_robot, unregister_robot


def _hexapod() -> Robot:
    return Robot(
        name="hexapod",
        mass=30.0,
        inertia=(0.25, 0.925, 1.125),  # a 0.6 × 0.3 × 0.1 m box of 30 kg
        hips=tuple((x, y, 0.0) for x in (0.25, 0.0, -0.25) for y in (0.15, -0.15)),
        leg_names=("LF", "RF", "LM", "RM", "LR", "RR"),
        leg_length=0.34,
        nominal_height=0.3,
        body_size=(0.6, 0.3, 0.1),
    )


GAITS = [
    # tripod: LF, RM, LR together, then RF, LM, RR
    Gait("tripod", 0.15, 0.15, (0.0, 0.5, 0.5, 0.0, 0.0, 0.5)),
    # wave: one leg at a time, back to front on each side
    Gait("wave", 0.5, 0.1, (4 / 6, 1 / 6, 2 / 6, 5 / 6, 0.0, 3 / 6)),
]
RANGES = ((0.0, 0.6), (-0.2, 0.2), (-0.4, 0.4))


@pytest.fixture(scope="module")
def hexapod():
    robot = _hexapod()
    ids = register_robot(robot, GAITS, RANGES)
    assert ids == ("so3loco/HexapodSRB-v0", "so3loco/Hexapod-v0")
    assert set(ids) <= set(env_ids())
    yield robot
    unregister_robot("hexapod")  # other tests see the built-in robots only
    assert "hexapod" not in ROBOTS and not set(ids) & set(env_ids())


def _walk(env_id, gait, speed, seconds):
    env = gym.make(env_id, gait=gait, command=(speed, 0.0, 0.0), action_mode="residual")
    env.reset(seed=0)
    start = env.unwrapped.state.p.copy()
    for _ in range(int(seconds / 0.025)):
        _, _, term, _, info = env.step(np.zeros(env.action_space.shape))
        assert not term, info.get("fall_reason")
    return float(env.unwrapped.state.p[0] - start[0]) / seconds


@pytest.mark.parametrize("gait, speed", [("tripod", 0.5), ("wave", 0.2)])
def test_the_hexapod_walks_as_a_single_rigid_body(hexapod, gait, speed):
    assert _walk("so3loco/HexapodSRB-v0", gait, speed, 5.0) > 0.8 * speed


def test_the_hexapod_walks_articulated(hexapod):
    assert _walk("so3loco/Hexapod-v0", "tripod", 0.4, 5.0) > 0.6 * 0.4


def test_a_registered_robot_object_is_an_env_argument(hexapod):
    env = so3loco.envs.LeggedEnv(robot=hexapod, gait="wave")
    assert env.robot is hexapod and env.action_space.shape == (18,)
    stranger = dataclasses.replace(_hexapod(), name="stranger")
    with pytest.raises(ValueError, match="register_robot"):
        so3loco.envs.LeggedEnv(robot=stranger)


def test_bad_registrations_are_refused_and_record_nothing():
    bad = dataclasses.replace(_hexapod(), name="hexapod_bad")
    with pytest.raises(ValueError, match="phase offsets"):
        register_robot(bad, [Gait("trot", 0.1, 0.2, (0.0, 0.5, 0.5, 0.0))], RANGES)
    with pytest.raises(ValueError, match="default_gait"):
        register_robot(bad, GAITS, RANGES, default_gait="gallop")
    with pytest.raises(ValueError, match="command_ranges"):
        register_robot(bad, GAITS, ((0.0, 1.0),))
    with pytest.raises(ValueError, match="ships with so3loco"):
        register_robot(dataclasses.replace(_hexapod(), name="quadruped"), GAITS, RANGES)
    assert "so3loco/HexapodBadSRB-v0" not in env_ids()
    assert "hexapod_bad" not in ROBOTS
    with pytest.raises(ValueError, match="ships with so3loco and cannot be unregistered"):
        unregister_robot("quadruped")


@pytest.mark.parametrize(
    "name, match",
    [
        ("go1", "ships with so3loco"),
        ("spot", "ships with so3loco"),
        ("quadruped_wall", "ships with so3loco"),
        ("biped", "ships with so3loco"),
        ("Quadruped", "lower-case identifier"),
    ],
)
def test_a_users_robot_cannot_take_a_shipped_name_or_id(name, match):
    ids, robots = set(env_ids()), dict(ROBOTS)
    ranges = gym.spec("so3loco/QuadrupedWallSRB-v0").kwargs
    with pytest.raises(ValueError, match=match):
        register_robot(dataclasses.replace(_hexapod(), name=name), GAITS, RANGES)
    assert set(env_ids()) == ids and dict(ROBOTS) == robots
    assert gym.spec("so3loco/QuadrupedWallSRB-v0").kwargs == ranges
    for shipped in ("go1", "spot", "quadruped_wall", "biped"):
        with pytest.raises(ValueError, match="cannot be unregistered"):
            unregister_robot(shipped)
    assert {"so3loco/Go1SRB-v0", "so3loco/Go1-v0", "so3loco/QuadrupedWallSRB-v0"} <= ids


def test_names_map_to_ids_one_to_one_and_a_second_registration_needs_replace():
    first = dataclasses.replace(_hexapod(), name="heavy")
    try:
        assert register_robot(first, GAITS, RANGES) == ("so3loco/HeavySRB-v0", "so3loco/Heavy-v0")
        with pytest.raises(ValueError, match="'so3loco/HeavySRB-v0', the id of the robot 'heavy'"):
            register_robot(dataclasses.replace(first, name="heavy_"), GAITS, RANGES)
        assert "heavy_" not in ROBOTS
        with pytest.raises(ValueError, match="replace=True"):
            register_robot(dataclasses.replace(first, mass=40.0), GAITS, RANGES)
        assert ROBOTS["heavy"].mass == first.mass
        again = dataclasses.replace(first, mass=40.0)
        assert register_robot(again, GAITS, RANGES, replace=True) == (
            "so3loco/HeavySRB-v0",
            "so3loco/Heavy-v0",
        )
        assert ROBOTS["heavy"] is again
        assert gym.make("so3loco/HeavySRB-v0").unwrapped.robot.mass == 40.0
    finally:
        unregister_robot("heavy")
    assert "so3loco/HeavySRB-v0" not in env_ids()


def test_the_cli_takes_a_registered_id(hexapod, tmp_path):
    from so3loco.train import cli

    code = cli.main(
        [
            "rollout",
            "HexapodSRB-v0",
            "--speed",
            "0.3",
            "--seconds",
            "0.5",
            "--quiet",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0 and (tmp_path / "metrics.json").exists()


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        (dict(mu=-1.0), "mu must be > 0"),
        (dict(mu=float("nan")), "mu must be finite"),
        (dict(mass=float("nan")), "mass must be finite"),
        (dict(leg_length=float("inf")), "leg_length must be finite"),
        (dict(f_max=40.0), "cannot hold its weight"),
        (
            dict(
                hips=((1.0, 0.0, 0.0),) * 3 + ((-1.0, 0.0, 0.0),) * 3,
                leg_length=0.25,
                nominal_height=0.2,
            ),
            "cannot reach",
        ),
        (dict(name="my robot"), "identifier"),
    ],
)
def test_an_unusable_robot_is_refused_by_its_reason_and_nothing_is_recorded(changes, match):
    before, ids = dict(ROBOTS), set(env_ids())
    with pytest.raises(ValueError, match=match):
        register_robot(
            dataclasses.replace(_hexapod(), **{"name": "hexapod_x", **changes}), GAITS, RANGES
        )
    assert dict(ROBOTS) == before and set(env_ids()) == ids


@pytest.mark.parametrize(
    ("t_stance", "t_swing", "offsets", "match"),
    [
        (-0.1, 0.2, (0.0,) * 6, "t_stance"),
        (0.1, float("nan"), (0.0,) * 6, "t_swing"),
        (0.1, 0.2, (0.0, 1.5, 0.0, 0.0, 0.0, 0.0), "offsets"),
    ],
)
def test_a_gait_with_a_negative_time_or_a_phase_outside_a_cycle_is_refused(
    t_stance, t_swing, offsets, match
):
    with pytest.raises(ValueError, match=match):
        Gait("bad", t_stance, t_swing, offsets)


def test_bench_robots_runs_a_users_robot_at_its_own_speeds_and_gaits(hexapod):
    """``bench robots`` on a user's id took the shipped robots' 1.0 m/s and ``trot``; it
    takes the robot's own gaits and the top of its own v_x range."""
    from so3loco.train.bench_robots import bench_robots

    rows = bench_robots(("HexapodSRB-v0",), episodes=1, seconds=0.5, progress=False, terrains=())
    top = RANGES[0][1]
    gaits = {g.name for g in GAITS if g.t_swing > 0}
    assert {r["gait"] for r in rows} == gaits
    assert max(r["speed"] for r in rows) == pytest.approx(top)
    flat = sorted({round(r["speed"], 6) for r in rows if not r["yaw_rate"]})
    assert flat == pytest.approx([f * top for f in (0.25, 0.5, 1.0)])
    assert any(r["yaw_rate"] for r in rows)  # the turn, at half its largest yaw rate
