"""Terrain: height fields, the procedural kinds, MuJoCo's copy, the planner and the env on it."""

import dataclasses

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import so3loco.envs  # noqa: F401
from so3loco.controller import GROUND, NMPC, ROBOTS, Command, PlanSpec, ReferenceAnchor, plan
from so3loco.controller.planner.swing import FOOT_CLEARANCE, SOLE_MARGIN, SwingPlan, clearing_apex
from so3loco.controller.terrain import FlatTerrain, HeightField, Terrain
from so3loco.envs.fidelity.scene import ELEVATION_SCALE, add_terrain, new_spec, set_terrain
from so3loco.envs.task.terrains import COURSE, TERRAIN_LEVELS, TERRAINS, make_terrain


def _field(seed=0, shape=(6, 9), spacing=0.1):
    rng = np.random.default_rng(seed)
    return HeightField(-0.3, -0.2, spacing, rng.uniform(0.0, 0.2, shape))


def _points(rng, field, n, margin=0.0):
    x0, x1, y0, y1 = field.extent
    return np.stack(
        [
            rng.uniform(x0 + margin, x1 - margin, n),
            rng.uniform(y0 + margin, y1 - margin, n),
            rng.uniform(0.0, 1.0, n),
        ],
        axis=-1,
    )


def test_height_field_interpolates_its_grid_and_is_the_floor_outside():
    f = _field()
    rows, cols = np.meshgrid(np.arange(6), np.arange(9), indexing="ij")
    grid = np.stack([f.x0 + 0.1 * cols, f.y0 + 0.1 * rows, np.zeros_like(rows, float)], axis=-1)
    np.testing.assert_allclose(f.elevation(grid), f.heights, rtol=0, atol=1e-12)
    # bilinear: the middle of a cell is the mean of its corners, an edge's middle its two's
    mid = np.array([f.x0 + 0.35, f.y0 + 0.25, 0.0])
    h = f.heights
    assert f.elevation(mid) == pytest.approx(h[2:4, 3:5].mean(), abs=1e-12)
    assert f.elevation(mid - [0.05, 0, 0]) == pytest.approx(h[2:4, 3].mean(), abs=1e-12)
    outside = np.array([[f.x0 - 0.01, 0.0, 0.0], [0.0, f.y0 + 0.51, 0.3], [9.0, 9.0, 0.0]])
    np.testing.assert_array_equal(f.elevation(outside), 0.0)
    p = np.array([0.1, 0.05, 0.7])
    assert f.height(p) == pytest.approx(0.7 - f.elevation(p), abs=1e-15)
    draped = f.drape(p)
    assert draped[2] == pytest.approx(f.elevation(p)) and np.all(draped[:2] == p[:2])


def test_height_field_normals_are_the_gradient_s():
    f = _field(1)
    rng = np.random.default_rng(2)
    # keep away from cell edges, where the bilinear gradient jumps
    cells = rng.integers(0, (8, 5), (40, 2))
    frac = rng.uniform(0.1, 0.9, (40, 2))
    p = np.stack(
        [
            f.x0 + 0.1 * (cells[:, 0] + frac[:, 0]),
            f.y0 + 0.1 * (cells[:, 1] + frac[:, 1]),
            np.zeros(40),
        ],
        axis=-1,
    )
    eps = 1e-6
    ex = (f.elevation(p + [eps, 0, 0]) - f.elevation(p - [eps, 0, 0])) / (2 * eps)
    ey = (f.elevation(p + [0, eps, 0]) - f.elevation(p - [0, eps, 0])) / (2 * eps)
    n = np.stack([-ex, -ey, np.ones(40)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    np.testing.assert_allclose(f.normals(p), n, rtol=0, atol=1e-7)
    assert np.all(f.normals(np.array([[5.0, 5.0, 0.0]])) == [0.0, 0.0, 1.0])
    # the contact frames of the limits carry those normals
    limits = f.force_limits(ROBOTS["quadruped"], p)
    np.testing.assert_allclose(limits.frame[..., :, 2], f.normals(p), atol=1e-12)


def test_peak_bounds_every_elevation_within_the_radius():
    f = _field(3)
    rng = np.random.default_rng(4)
    for _ in range(20):
        c = _points(rng, f, 1)[0]
        r = rng.uniform(0.0, 0.3)
        around = c + np.concatenate([rng.uniform(-r, r, (200, 2)), np.zeros((200, 1))], axis=1)
        assert f.peak(c, r) >= f.elevation(around).max() - 1e-12
    assert f.peak(np.array([9.0, 9.0, 0.0]), 0.1) == 0.0


def test_height_field_refuses_bad_grids():
    for bad, match in (
        (dict(heights=np.zeros(4)), "n_rows, n_cols"),
        (dict(heights=-np.ones((3, 3))), "≥ 0"),
        (dict(heights=np.full((3, 3), np.nan)), "finite"),
        (dict(spacing=0.0), "spacing"),
    ):
        kwargs = dict(x0=0.0, y0=0.0, spacing=0.1, heights=np.zeros((3, 3))) | bad
        with pytest.raises(ValueError, match=match):
            HeightField(**kwargs)


def test_flat_terrain_answers_as_the_surface():
    t = FlatTerrain(GROUND)
    assert isinstance(t, Terrain) and isinstance(_field(), Terrain)
    p = np.random.default_rng(5).normal(size=(7, 3))
    assert t.drape(p) is p
    np.testing.assert_array_equal(t.height(p), GROUND.height(p))
    np.testing.assert_array_equal(t.elevation(p), 0.0)
    assert t.force_limits(ROBOTS["quadruped"], p).uniform and t.peak(p[0], 1.0) == 0.0


@pytest.mark.parametrize("name", [n for n in TERRAINS if TERRAINS[n].relief is not None])
def test_terrain_kinds_are_seeded_graded_and_start_flat(name):
    a = make_terrain(name, 4, np.random.default_rng(7))
    b = make_terrain(name, 4, np.random.default_rng(7))
    c = make_terrain(name, 4, np.random.default_rng(8))
    np.testing.assert_array_equal(a.heights, b.heights)
    assert not np.array_equal(a.heights, c.heights)
    assert a.heights.shape == (len(COURSE.ys), len(COURSE.xs)) and a.name == name
    assert a.heights.min() >= 0.0 and a.heights.max() <= ELEVATION_SCALE
    start = COURSE.xs < COURSE.relief_start
    assert np.all(a.heights[:, start] == 0.0)  # the robot starts on the floor
    tops = [
        make_terrain(name, lvl, np.random.default_rng(7)).heights.max()
        for lvl in (0, 4, TERRAIN_LEVELS - 1)
    ]
    assert tops[0] < tops[1] < tops[2]


def test_make_terrain_refuses_bad_names_and_levels_and_flat_draws_nothing():
    with pytest.raises(ValueError, match="valid terrains"):
        make_terrain("moon", 0, np.random.default_rng(0))
    for level, err in ((10, ValueError), (-1, ValueError), (1.0, TypeError), (True, TypeError)):
        with pytest.raises(err, match="terrain_level"):
            make_terrain("rough", level, np.random.default_rng(0))
    rng = np.random.default_rng(0)
    before = rng.bit_generator.state
    assert isinstance(make_terrain("flat", 3, rng), FlatTerrain)
    assert rng.bit_generator.state == before


def test_mujoco_s_height_field_is_the_terrain_s():
    f = make_terrain("rough", 9, np.random.default_rng(1))
    spec = new_spec(1e-3, mujoco.mjtIntegrator.mjINT_EULER)
    add_terrain(spec, f)
    model = spec.compile()
    set_terrain(model, f)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng(2)
    geom = np.zeros(1, np.int32)

    def ray(p):
        return 5.0 - mujoco.mj_ray(
            model, data, np.array([p[0], p[1], 5.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geom
        )

    r, c = rng.integers(1, f.heights.shape[0] - 1, 30), rng.integers(1, f.heights.shape[1] - 1, 30)
    for i, j in zip(r, c, strict=True):
        x, y = f.x0 + j * f.spacing, f.y0 + i * f.spacing
        assert ray((x, y)) == pytest.approx(f.heights[i, j], abs=1e-5)
    # inside a cell, MuJoCo's two triangles and the bilinear surface part by ≤ ¼ of the twist
    for p in _points(rng, f, 30, margin=0.1):
        (h00, h01, h10, h11), *_ = f._cells(p)
        assert abs(ray(p) - f.elevation(p)) <= 0.25 * abs(h00 - h01 - h10 + h11) + 1e-5
    with pytest.raises(ValueError, match="range"):
        set_terrain(model, dataclasses.replace(f, heights=f.heights * 100))


def test_the_planner_over_a_zero_height_field_solves_as_over_the_plane():
    """Per-point limits, draping and the riding reference change nothing on a level grid."""
    env = gym.make("so3loco/QuadrupedSRB-v0", action_mode="residual", command=(1.0, 0.0, 0.0))
    env.reset(seed=3)
    u = env.unwrapped
    level = HeightField(-2.0, -2.0, 0.1, np.zeros((41, 41)))
    flat, grid = NMPC(u.robot), NMPC(u.robot)
    for _ in range(15):
        loop = u.loop
        spec = PlanSpec(
            u.robot, u.gait, GROUND, u.controller.config.horizon, u.controller.config.dt
        )
        args = (loop.clock, u.state, loop.feet, loop.anchor, u.command)
        a, b = plan(spec, *args), plan(dataclasses.replace(spec, terrain=level), *args)
        assert not b.limits.uniform
        np.testing.assert_allclose(b.footholds, a.footholds, rtol=0, atol=1e-15)
        sa, sb = flat.solve(u.state, a), grid.solve(u.state, b)
        np.testing.assert_allclose(sb.forces, sa.forces, rtol=0, atol=1e-9)
        env.step(np.zeros(12))


def test_the_planner_puts_footholds_frames_and_reference_on_the_relief():
    slope = np.tile(0.2 * np.clip(np.arange(81) * 0.05 - 0.5, 0.0, None), (41, 1))  # grade 0.2
    ramp = HeightField(-1.0, -1.0, 0.05, slope)
    robot = ROBOTS["quadruped"]
    env = gym.make("so3loco/QuadrupedSRB-v0", action_mode="residual", command=(1.0, 0.0, 0.0))
    env.reset(seed=0)
    u = env.unwrapped
    state = dataclasses.replace(u.state, p=u.state.p + [0.6, 0.0, 0.02])
    anchor = ReferenceAnchor(state.p.copy(), 0.0)
    spec = PlanSpec(robot, u.gait, GROUND, 10, 0.025)
    prob = plan(
        dataclasses.replace(spec, terrain=ramp),
        0.1,
        state,
        u.loop.feet + [0.6, 0, 0.02],
        anchor,
        Command(1.0, 0.0, 0.0, 0.3),
    )
    new = prob.contact.copy()
    new[1:] &= ~prob.contact[:-1]
    new[0] = False
    ks, legs = np.nonzero(new)
    assert ks.size
    feet = prob.footholds[ks, legs]
    np.testing.assert_allclose(feet[:, 2], ramp.elevation(feet), atol=1e-12)
    np.testing.assert_allclose(prob.limits.frame[ks, legs][:, :, 2], ramp.normals(feet), atol=1e-12)
    hips = prob.reference.p[:, None, :] + np.einsum(
        "kij,lj->kli", prob.reference.R, robot.hip_array
    )
    # the reference rides the ground under the hips, above the plane's height
    flat = plan(spec, 0.1, state, u.loop.feet, anchor, Command(1.0, 0.0, 0.0, 0.3))
    rise = prob.reference.p[:, 2] - flat.reference.p[:, 2]
    assert np.all(rise > 0.0)
    np.testing.assert_allclose(rise, ramp.elevation(hips).mean(axis=1), atol=0.03)


@pytest.mark.parametrize("x_start", [-0.075, -0.08, -0.2, 0.02])
def test_the_swing_path_clears_the_edges_it_crosses_with_the_margin(x_start):
    """Densely along the path SwingPlan draws, from s = 0.15 to 0.85, the foot stays above
    the highest ground within FOOT_CLEARANCE along its track by the base apex's lift and at
    least half of SOLE_MARGIN (the apex is found on 15 samples; without the margin the sole
    came to 1.7 mm under that lift): stepping up from 2.5 and 3 cm behind a riser's ramp,
    from a tread's middle, and along the upper tread."""
    step = np.zeros((21, 41))
    step[:, 20:] = 0.12  # a 12 cm step; its ramp lies between x = -0.05 and 0
    field = HeightField(-1.0, -0.5, 0.05, step)
    start = np.array([[x_start, 0.0, field.elevation(np.array([x_start, 0.0, 0.0]))]])
    target = np.array([[x_start + 0.3, 0.0, 0.12]])
    apex = clearing_apex(field, start, target, 0.085)
    swing = SwingPlan(start, target, np.zeros(1), np.ones(1), np.array([0.0, 0.0, 1.0]), apex)
    times = np.linspace(0.15, 0.85, 701)
    path = swing.reference_many(times)[0][:, 0]  # (T, 3)
    width = np.linspace(-1, 1, 13) * FOOT_CLEARANCE
    sides = path[:, None, :] + np.stack([width, 0 * width, 0 * width], axis=-1)
    ground = field.elevation(sides).max(axis=1)
    margin = 0.085 * 16 * times**2 * (1 - times) ** 2
    assert np.all(path[:, 2] >= ground + margin + 0.5 * SOLE_MARGIN)
    assert apex[0] >= 0.085
    flat = clearing_apex(FlatTerrain(GROUND), start, target, 0.085)
    np.testing.assert_array_equal(flat, 0.085)


def test_a_foot_sunk_into_a_soft_contact_gets_the_apex_of_one_on_the_ground():
    """Go1's rubber feet sink 2 cm into the ground: a swing from 5 cm behind a riser, its
    start 2 cm under the tread, is given the apex of the same swing from the tread's
    surface (on the sunk start the tread itself counted as relief, divided by the lift's
    shape next to the start: an apex of 0.28 m threw Go1's foot over the last riser)."""
    step = np.zeros((21, 41))
    step[:, 21:] = 0.04  # a 4 cm riser
    field = HeightField(-1.0, -0.5, 0.05, step)
    surface = np.array([[-0.05, 0.0, 0.0]])
    target = np.array([[0.12, 0.0, 0.04]])
    on_ground = clearing_apex(field, surface, target, 0.1)
    sunk = clearing_apex(field, surface - [0.0, 0.0, 0.02], target - [0.0, 0.0, 0.02], 0.1)
    np.testing.assert_allclose(sunk, on_ground, rtol=0, atol=1e-12)
    assert on_ground[0] < 0.25


def test_env_arguments_and_check_env():
    with pytest.raises(ValueError, match="valid"):
        gym.make("so3loco/QuadrupedSRB-v0", terrain="lava")
    with pytest.raises(ValueError, match="terrain_level"):
        gym.make("so3loco/QuadrupedSRB-v0", terrain="rough", terrain_level=10)
    with pytest.raises(ValueError, match="surface='ground'"):
        gym.make("so3loco/QuadrupedWallSRB-v0", terrain="stairs")
    with pytest.raises(TypeError, match="terrain_aware"):
        gym.make("so3loco/QuadrupedSRB-v0", terrain="rough", terrain_aware="yes")
    for env_id in ("so3loco/QuadrupedSRB-v0", "so3loco/Quadruped-v0"):
        for aware in (True, False):
            env = gym.make(env_id, terrain="stairs", terrain_level=3, terrain_aware=aware)
            check_env(env.unwrapped, skip_render_check=True)
    env = gym.make("so3loco/QuadrupedSRB-v0", terrain="rough")
    with pytest.raises(ValueError, match="terrain_level"):
        env.unwrapped.terrain_level = 12
    assert env.unwrapped.terrain_level == 0


def test_each_reset_draws_its_episode_s_terrain():
    env = gym.make("so3loco/Quadruped-v0", terrain="rough", terrain_level=5)
    u = env.unwrapped
    env.reset(seed=1)
    first = u.terrain.heights
    m = u.fidelity.model
    np.testing.assert_allclose(m.hfield_data * ELEVATION_SCALE, first.ravel(), atol=1e-6)
    env.reset(seed=2)
    assert not np.array_equal(u.terrain.heights, first)
    np.testing.assert_allclose(
        m.hfield_data * ELEVATION_SCALE, u.terrain.heights.ravel(), atol=1e-6
    )
    env.reset(seed=1)
    np.testing.assert_array_equal(u.terrain.heights, first)
    u.terrain_level = 9  # a curriculum's move: the next reset draws the harder relief
    env.reset(seed=1)
    assert u.terrain.heights.max() > first.max()


@pytest.mark.parametrize("aware", [True, False])
def test_the_srb_quadruped_on_stairs(aware):
    """Aware, it climbs the first flight with its feet on the treads; blind, it plans for the
    floor: its swing targets lie on the plane, under the treads, and its body stays at the
    floor's height until the treads come too close."""
    env = gym.make(
        "so3loco/QuadrupedSRB-v0",
        action_mode="residual",
        command=(1.0, 0.0, 0.0),
        terrain="stairs",
        terrain_level=4,
        terrain_aware=aware,
    )
    env.reset(seed=0)
    u = env.unwrapped
    below = 0
    for _ in range(120):  # 3 s: past x = 2.5 m, on the flight
        _, _, term, _, info = env.step(np.zeros(12))
        if term:  # blind: the body stays at the floor's height while the treads rise
            assert not aware and info["fall_reason"] == "height_low"
            break
        feet = u.loop.feet[u.loop.contact]
        np.testing.assert_allclose(feet[:, 2], u.terrain.elevation(feet), atol=1e-9)
        swing = ~u.loop.contact
        below += int(
            np.sum(u.swing.target[swing, 2] < u.terrain.elevation(u.swing.target[swing]) - 1e-3)
        )
    if aware:
        assert u.state.p[2] - u.terrain.elevation(u.state.p) == pytest.approx(0.3, abs=0.06)
        assert u.terrain.elevation(u.state.p) > 0.1 and below == 0
    else:
        assert below > 0


def test_one_point_s_elevation_is_the_array_s():
    f = _field(6)
    rng = np.random.default_rng(7)
    p = np.concatenate([_points(rng, f, 50), [[9.0, 0.0, 0.0], [f.x0, f.y0, 0.0]]])
    for q, e in zip(p, f.elevation(p), strict=True):
        assert f.elevation(q) == pytest.approx(e, abs=1e-15)
        assert f.height(q) == pytest.approx(q[2] - e, abs=1e-15)


def test_settle_moves_footholds_off_a_stair_edge_to_the_nearest_even_spot():
    step = np.zeros((21, 41))
    step[:, 20:] = 0.1  # grid x = -1.0 + 0.05 c: the edge's ramp lies between x = -0.05 and 0
    field = HeightField(-1.0, -0.5, 0.05, step)
    on_edge = np.array([[-0.02, 0.0, 0.0], [0.01, 0.1, 0.0]])
    settled = field.settle(on_edge)
    np.testing.assert_array_equal(settled[:, 1:], on_edge[:, 1:])  # moved along x only here
    for p in settled:
        assert abs(p[0] - (-0.025)) >= 0.05 - 1e-9  # a foot's width (3 cm) clear of the ramp
        assert np.linalg.norm(p - on_edge[np.argmin(np.abs(settled[:, 0] - p[0]))]) <= 0.1 + 1e-9
    far = np.array([[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]])  # even already: they stay
    np.testing.assert_array_equal(field.settle(far), far)
    ramp = HeightField(-1.0, -0.5, 0.05, np.tile(0.2 * np.arange(41) * 0.05, (21, 1)))
    mid = np.array([[0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(ramp.settle(mid), mid)  # a uniform slope is even
    assert FlatTerrain(GROUND).settle(mid) is mid


def test_settle_moves_footholds_off_the_middle_of_a_riser_s_ramp_onto_a_tread():
    """A 12 cm step is a plane of grade 2.4 across its grid cell: it bends nowhere inside, but
    no foot stands there (the case a bend test alone calls even)."""
    step = np.zeros((21, 41))
    step[:, 20:] = 0.12  # the ramp lies between x = -0.05 and 0
    field = HeightField(-1.0, -0.5, 0.05, step)
    mid = np.array([[-0.025, 0.0, 0.0], [-0.02, 0.1, 0.0]])
    settled = field.settle(mid)
    e = field.elevation(settled[:, None, :] + np.array([[-0.03, 0, 0], [0, 0, 0], [0.03, 0, 0]]))
    np.testing.assert_allclose(e - e[:, 1:2], 0.0, atol=1e-12)  # level 3 cm around: a tread
    assert np.all(np.abs(settled[:, 0] + 0.025) >= 0.05 - 1e-9)
    grade = HeightField(-1.0, -0.5, 0.05, np.tile(0.35 * np.arange(41) * 0.05, (21, 1)))
    np.testing.assert_array_equal(grade.settle(mid), mid)  # a slope a foot stands on stays


def test_the_height_scan_block_reads_the_terrain_in_the_heading_frame():
    from so3loco.envs.observation import SCAN_POINTS, height_scan

    env = gym.make(
        "so3loco/QuadrupedSRB-v0", terrain="stairs", terrain_level=5, obs_blocks=("height_scan",)
    )
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0, options={"orientation": (0.0, 0.0, 0.5)})
    u = env.unwrapped
    scan = obs[u.obs_layout["height_scan"]]
    assert scan.shape == (77,)
    s = u.state
    yaw = np.arctan2(s.R[1, 0], s.R[0, 0])
    c, si = np.cos(yaw), np.sin(yaw)
    q = s.p + SCAN_POINTS @ np.array([[c, -si, 0], [si, c, 0], [0, 0, 1]]).T
    np.testing.assert_allclose(scan, s.p[2] - u.terrain.elevation(q), rtol=0, atol=1e-5)
    # on the floor's start zone every entry is the height; ahead, the first step shows
    flat = gym.make("so3loco/QuadrupedSRB-v0", obs_blocks=("height_scan",))
    obs, _ = flat.reset(seed=0)
    np.testing.assert_allclose(
        obs[flat.unwrapped.obs_layout["height_scan"]],
        obs[flat.unwrapped.obs_layout["height"]][0],
        atol=1e-6,
    )
    far = dataclasses.replace(s, p=np.array([0.75, 0.0, 0.3]), R=np.eye(3))
    ahead = height_scan(u.terrain, far.R, far.p).reshape(11, 7)
    assert np.all(ahead[-1] < 0.3 - 0.05) and np.all(ahead[0] == pytest.approx(0.3))


def test_the_curriculum_moves_the_level_with_the_distance_made_good():
    from so3loco.envs import TerrainCurriculum

    with pytest.raises(ValueError, match="demote"):
        TerrainCurriculum(gym.make("so3loco/QuadrupedSRB-v0"), promote=0.2, demote=0.5)
    base = gym.make(
        "so3loco/QuadrupedSRB-v0",
        action_mode="residual",
        command=(1.0, 0.0, 0.0),
        terrain="rough",
        terrain_level=2,
        max_episode_steps=40,
    )
    env = TerrainCurriculum(base)
    _, info = env.reset(seed=0)
    assert info["terrain_level"] == 2
    for _ in range(40):  # the expert walks the whole second: promoted
        _, _, term, trunc, info = env.step(np.zeros(12))
        if term or trunc:
            break
    assert trunc and not term and env.unwrapped.terrain_level == 3 and env.history == [2]
    env.reset(seed=1)
    plain = gym.make(
        "so3loco/QuadrupedSRB-v0",
        action_mode="grf",
        command=(1.0, 0.0, 0.0),
        terrain="rough",
        max_episode_steps=40,
    )
    grf = TerrainCurriculum(plain)
    grf.unwrapped.terrain_level = 4
    grf.reset(seed=0)
    for _ in range(40):  # zero forces: it falls, demoted
        _, _, term, trunc, _ = grf.step(-np.ones(12))
        if term or trunc:
            break
    assert term and grf.unwrapped.terrain_level == 3


def test_the_curriculum_tops_out_at_the_hardest_level_and_bottoms_out_at_zero():
    """Promoted from the hardest level it stays there (9, the last of 0 … 9); demoted from 0
    it stays at 0."""
    from so3loco.envs import TerrainCurriculum

    for start, action, end in ((9, np.zeros(12), 9), (8, np.zeros(12), 9), (0, -np.ones(12), 0)):
        mode = "residual" if action[0] == 0 else "grf"
        base = gym.make(
            "so3loco/QuadrupedSRB-v0",
            action_mode=mode,
            command=(0.3, 0.0, 0.0),
            terrain="rough",
            max_episode_steps=20,
        )
        env = TerrainCurriculum(base, promote=0.5, demote=0.1)
        env.unwrapped.terrain_level = start
        env.reset(seed=0)
        for _ in range(20):
            _, _, term, trunc, _ = env.step(action)
            if term or trunc:
                break
        assert env.unwrapped.terrain_level == end, (start, end)


def test_the_actions_limits_are_the_plans_on_a_slope():
    """The residual base is the NMPC's force, unclipped: the action's limits at each stance
    foot are the contact frames the plan's first step used (a flat pyramid would clip the
    uphill friction the tilted cones allow)."""
    env = gym.make(
        "so3loco/QuadrupedSRB-v0",
        action_mode="residual",
        command=(1.0, 0.0, 0.0),
        terrain="slopes",
        terrain_level=9,
    )
    env.reset(seed=0)
    u = env.unwrapped
    tilted = 0
    for _ in range(160):
        sol, contact = u.loop.solution, u.loop.contact.copy()
        np.testing.assert_allclose(
            u.loop.limits.frame[..., 2], u.terrain.normals(u.loop.feet), atol=1e-12
        )
        _, _, term, _, info = env.step(np.zeros(12))
        assert not term
        np.testing.assert_allclose(
            info["forces"], np.where(contact[:, None], sol.u0, 0.0), rtol=0, atol=1e-6
        )
        tilted += int(np.any(u.terrain.normals(u.loop.feet)[:, 2] < 0.97))
    assert tilted > 40  # the feet stood on the slope


@pytest.mark.parametrize("name", list(TERRAINS))
def test_check_env_on_every_terrain_kind(name):
    env = gym.make(
        "so3loco/QuadrupedSRB-v0",
        terrain=name,
        terrain_level=5,
        obs_blocks=("height_scan",),
        privileged_info=True,
    )
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("level", [0, 5, TERRAIN_LEVELS - 1])
def test_flights_of_stairs_follow_one_another_to_the_end_of_the_course(level):
    """Flights of 6 steps up and 6 down (treads 0.3 m, landings 1.2 m: 5.4 m a flight with
    its landings) fill the relief's part of the course: less than one flight's length of
    floor is left after the last."""
    t = make_terrain("stairs", level, np.random.default_rng(3))
    profile = t.heights[0]
    rise = np.diff(profile)
    ups, downs = int((rise > 1e-9).sum()), int((rise < -1e-9).sum())
    assert ups == downs and ups % 6 == 0 and ups >= 6
    last = COURSE.xs[np.nonzero(profile)[0][-1]]
    assert COURSE.relief_end - last < 5.4
