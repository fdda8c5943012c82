"""The floor meeting a wall: the terrain's answers, the maneuver, the planner and the climb."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import so3loco.envs  # noqa: F401
from so3loco.controller import GROUND, ROBOTS, WALL, floor_to_wall, so3
from so3loco.controller.planner.maneuvers import WALL_DISTANCE
from so3loco.controller.terrain import FloorWall, Terrain
from so3loco.envs.fidelity.scene import collision_planes
from so3loco.envs.task.terrains import make_terrain
from so3loco.train.bench_controllers import _record_climb, climbed
from so3loco.train.rollout import EpisodeLog

ENV_ID = "so3loco/QuadrupedFloorToWallSRB-v0"


def _first_hit(wall_x, p, d, t_max=5.0, n=200001):
    """The first point of the ray p + t d inside the solid (z < 0 or x > wall_x), marched."""
    t = np.linspace(0.0, t_max, n)
    q = p + t[:, None] * d
    inside = (q[:, 2] <= 0.0) | (q[:, 0] >= wall_x)
    return q[np.argmax(inside)] if inside.any() else None


def test_land_meets_the_face_the_ray_reaches_first():
    ter = FloorWall(1.0)
    assert isinstance(ter, Terrain)
    rng = np.random.default_rng(3)
    p = np.c_[rng.uniform(0.2, 0.95, 40), rng.uniform(-0.5, 0.5, 40), rng.uniform(0.05, 0.9, 40)]
    ang = rng.uniform(0.0, 0.5 * np.pi, 40)  # from straight down to straight at the wall
    d = np.c_[np.sin(ang), np.zeros(40), -np.cos(ang)]
    got = ter.land(p, d)
    for i in range(40):
        np.testing.assert_allclose(got[i], _first_hit(1.0, p[i], d[i]), atol=1e-4)
    on_wall = ter.on_wall(got)
    assert on_wall.any() and (~on_wall).any()
    np.testing.assert_array_equal(got[on_wall, 0], 1.0)  # exactly on the face
    np.testing.assert_array_equal(got[~on_wall, 2], 0.0)
    np.testing.assert_allclose(ter.height(got), 0.0, atol=1e-12)
    # a ray that meets neither face drops onto the nearer one
    away = ter.land(np.array([[0.9, 0.0, 0.5], [0.2, 0.0, 0.1]]), np.array([-1.0, 0.0, 0.0]))
    np.testing.assert_allclose(away, [[1.0, 0.0, 0.5], [0.2, 0.0, 0.0]])


def test_each_face_answers_with_its_own_normal_frame_and_pull():
    ter = FloorWall(1.0, f_pull=300.0)
    robot = ROBOTS["quadruped"]
    pts = np.array([[0.5, 0.0, 0.0], [1.0, 0.1, 0.6], [0.2, 0.0, 0.3], [0.9, 0.0, 0.5]])
    np.testing.assert_allclose(ter.height(pts), [0.0, 0.0, 0.3, 0.1])
    np.testing.assert_allclose(ter.normals(pts), [[0, 0, 1], [-1, 0, 0], [0, 0, 1], [-1, 0, 0]])
    lim = ter.force_limits(robot, pts[:2])
    np.testing.assert_array_equal(lim.frame[0], GROUND.frame)
    np.testing.assert_array_equal(lim.frame[1], WALL.frame)  # section V-C's wall, moved
    np.testing.assert_array_equal(lim.f_pull, [0.0, 300.0])
    np.testing.assert_array_equal(lim.fn_min, [robot.f_min, -300.0])
    # a foot on the wall holds the robot's weight share by adhesion; on the floor it cannot
    hang = np.array([[0.0, 0.0, robot.mass * 9.81 / 4], [0.0, 0.0, robot.mass * 9.81 / 4]])
    held = lim.project(hang, np.array([True, True]))
    np.testing.assert_allclose(held[1], hang[1])
    np.testing.assert_allclose(ter.planes, [[-1.0, 0.0, 0.0, -1.0]])
    for bad in (np.nan, "1"):
        with pytest.raises(ValueError, match="wall_x"):
            FloorWall(bad)
    with pytest.raises(ValueError, match="f_pull"):
        FloorWall(1.0, f_pull=-1.0)


def test_the_terrain_kind_and_the_model_s_wall():
    ter = make_terrain("floor_to_wall", 3, np.random.default_rng(0))
    assert ter == FloorWall(WALL_DISTANCE)
    with pytest.raises(ValueError, match="ground"):
        make_terrain("floor_to_wall", 0, np.random.default_rng(0), WALL)
    env = gym.make(ENV_ID)
    u = env.unwrapped
    m, d = u.fidelity.model, u.fidelity.data
    mujoco.mj_forward(m, d)
    geomid = np.array([-1], dtype=np.int32)
    hit = mujoco.mj_ray(
        m, d, np.array([0.0, 0.0, 0.6]), np.array([1.0, 0.0, 0.0]), None, 1, -1, geomid
    )
    assert hit == pytest.approx(WALL_DISTANCE, abs=1e-9)
    assert m.geom(geomid[0]).name.startswith("terrain_face")
    np.testing.assert_allclose(
        collision_planes(u.surface, ter), [[0, 0, 1, 0], [-1, 0, 0, -WALL_DISTANCE]]
    )
    with pytest.raises(ValueError, match="faces"):
        u.fidelity.set_terrain(FloorWall(2.0))


def test_the_maneuver_turns_a_quarter_onto_the_wall_on_a_consistent_reference():
    m = floor_to_wall()
    # a quarter turn nose-up about y, and no more along the way
    np.testing.assert_allclose(so3.log(m.rotation[-1]), [0.0, -0.5 * np.pi, 0.0], atol=1e-12)
    assert m.arc() == pytest.approx(0.5 * np.pi, abs=1e-9) and m.surface_turns
    dt = np.diff(m.times)
    # ω is the derivative of Q on the manifold: Log(Q_kᵀ Q_k+1) / Δt, in the body
    steps = so3.log(np.einsum("kji,kjl->kil", m.rotation[:-1], m.rotation[1:])) / dt[:, None]
    body = np.einsum("kji,kj->ki", m.rotation[:-1], 0.5 * (m.rate[1:] + m.rate[:-1]))
    np.testing.assert_allclose(steps, body, atol=2e-3)
    np.testing.assert_allclose(
        np.diff(m.dp, axis=0) / dt[:, None], 0.5 * (m.dv[1:] + m.dv[:-1]), rtol=0, atol=2e-3
    )
    np.testing.assert_allclose(m.dv[[0, -1]], 0.0, atol=1e-9)
    # it starts standing, walks the gait's pattern and ends facing up the wall, the COM
    # beside it: x within the hip-to-wall reach of the wall, risen by the climb
    assert m.phases[0].name == "stand" and all(m.phases[0].contact)
    assert {p.name for p in m.phases[1:]} == {"trot"} and m.t_stance == 0.25
    R = m.reference(GROUND.frame, np.zeros(3), [m.times[-1]])[0][0]
    np.testing.assert_allclose(R[:, 0], [0.0, 0.0, 1.0], atol=1e-12)  # nose up
    np.testing.assert_allclose(R[:, 2], [-1.0, 0.0, 0.0], atol=1e-12)  # belly to the wall
    assert 0.2 < WALL_DISTANCE - m.dp[-1, 0] < 0.3
    assert m.episode_time == pytest.approx(m.times[-1])
    for name in ("speed", "t_turn", "gap", "crouch", "climb"):
        with pytest.raises(ValueError, match=rf"^floor_to_wall {name} must be a positive"):
            floor_to_wall(**{name: 0.0})
    with pytest.raises(ValueError, match="leaves no walk"):
        floor_to_wall(wall_distance=0.3)
    with pytest.raises(ValueError, match="legs"):
        floor_to_wall(n_legs=3)


def test_along_the_reference_every_hip_reaches_a_face_within_its_leg():
    """The design property the maneuver's path is built for (module docstring)."""
    robot = ROBOTS["quadruped"]
    m = floor_to_wall()
    ter = FloorWall(WALL_DISTANCE)
    t = np.arange(0.0, m.times[-1], 0.01)
    R, _, p, _ = m.reference(GROUND.frame, np.array([0.0, 0.0, m.height]), t)
    half = 0.5 * np.array(robot.body_size)
    corners = half * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    faces = set()
    for Rk, pk in zip(R, p, strict=True):
        hips = pk + robot.hip_array @ Rk.T
        feet = ter.land(hips, -Rk[:, 2])
        reach = np.linalg.norm(feet - hips, axis=1)
        assert np.all(reach < robot.leg_length), (pk, reach)
        assert ter.height(pk + corners @ Rk.T).min() > 0.03  # the trunk clears both faces
        faces.add(tuple(ter.on_wall(feet)))
    # the front feet go onto the wall first, the hind ones last
    assert (False,) * 4 in faces and (True, True, False, False) in faces and (True,) * 4 in faces


def test_the_planner_steps_onto_the_wall_in_the_turned_body_s_plane():
    env = gym.make(ENV_ID, action_mode="residual")
    env.reset(seed=0)
    u = env.unwrapped
    onto_wall = 0
    for _ in range(int(5.5 / 0.025)):  # to half-way through the turn
        env.step(np.zeros(12, np.float32))
        prob = u.plan_problem()
        on = prob.contact
        wall = u.terrain.on_wall(prob.footholds) & on
        onto_wall = max(onto_wall, int(wall[0].sum()))
        # each stance point's limits are its face's: the wall's frame and pull on the wall
        n = prob.limits.frame[..., :, 2]
        np.testing.assert_array_equal(n[wall], np.broadcast_to([-1.0, 0.0, 0.0], n[wall].shape))
        np.testing.assert_array_equal(prob.limits.f_pull[wall], u.terrain.f_pull)
        np.testing.assert_array_equal(prob.limits.f_pull[on & ~wall], 0.0)
        np.testing.assert_allclose(u.terrain.height(prob.footholds[on]), 0.0, atol=1e-12)
    assert onto_wall == 2  # the front pair stands on the wall half-way through


def test_the_nmpc_climbs_from_the_floor_onto_the_wall():
    env = gym.make(ENV_ID, action_mode="residual")
    assert env.spec.max_episode_steps == round(floor_to_wall().episode_time / 0.025)
    env.reset(seed=1)
    log = EpisodeLog(seed=1)
    for _ in range(env.spec.max_episode_steps):
        _, _, term, trunc, info = env.step(np.zeros(12, np.float32))
        log.reach_violations += info["reach_violations"]
        _record_climb(log, env, info)
        if term:
            log.fell = True
            break
    assert climbed(log), (info.get("fall_reason"), log.extra)
    assert log.reach_violations <= 5
    R = env.unwrapped.state.R
    assert so3.log(R)[1] == pytest.approx(-0.5 * np.pi, abs=0.1)


def test_check_env_on_the_floor_to_wall_id():
    check_env(gym.make(ENV_ID).unwrapped, skip_render_check=True)
