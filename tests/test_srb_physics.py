"""The compiled SRB period (envs/fidelity/srb_physics.py) against closed forms and against
mj_step."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import so3loco.envs  # noqa: F401
from so3loco.controller import GROUND, ROBOTS, WALL, BodyState, so3
from so3loco.envs.fidelity import srb_physics
from so3loco.envs.fidelity.srb_fidelity import SRBFidelity

H = 1e-3
FAR = np.array([[0.0, 0.0, 1.0, -100.0]])  # a plane no corner comes near


def _trunk_of(fidelity) -> int:
    """The trunk's body id, by its name in the model."""
    import mujoco

    return mujoco.mj_name2id(fidelity.model, mujoco.mjtObj.mjOBJ_BODY, "trunk")


def _quat_of(R):
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).ravel())
    return q


def _mat_of(q):
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, q)
    return R.reshape(3, 3)


def _free(qpos, qvel, inertia, n, gravity=(0.0, 0.0, 0.0)):
    """No forces: a free body (10 kg) under ``gravity`` alone."""
    zero = np.zeros(3)
    return srb_physics.srb_period(
        qpos,
        qvel,
        zero,
        zero,
        zero,
        10.0,
        np.asarray(inertia, float),
        np.asarray(gravity, float),
        H,
        n,
        np.full(3, 0.1),
        FAR,
    )


def test_a_free_sphere_moves_in_closed_form():
    """Equal inertias, no torque: R(t) = R₀ Exp(w t), p(t) = p₀ + v₀ t + g t²/2."""
    R0 = so3.exp(np.array([0.3, -0.2, 0.5]))
    w = np.array([0.7, -0.4, 1.1])
    p0, v0, g = np.array([0.1, 0.2, 1.0]), np.array([0.5, -0.3, 0.2]), np.array([0.0, 0.0, -9.81])
    qpos, qvel = np.r_[p0, _quat_of(R0)], np.r_[v0, w]
    status, steps = _free(qpos, qvel, (0.2, 0.2, 0.2), 500, gravity=g)
    assert (status, steps) == (srb_physics.FREE, 500)
    t = 500 * H
    np.testing.assert_allclose(_mat_of(qpos[3:]), R0 @ so3.exp(w * t), rtol=0, atol=1e-12)
    np.testing.assert_allclose(qpos[:3], p0 + v0 * t + 0.5 * g * t * t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(qvel, np.r_[v0 + g * t, w], rtol=0, atol=1e-12)


def test_torque_free_tumbling_keeps_the_angular_momentum_and_the_energy():
    """Unequal inertias: w changes (Euler's equations), R I w and ½ wᵀ I w do not."""
    inertia = np.array([0.1, 0.3, 0.4])
    w0 = np.array([0.5, 2.0, -0.3])  # near the unstable middle axis: a strong tumble
    qpos, qvel = np.r_[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], np.r_[0.0, 0.0, 0.0, w0]
    L0, E0 = inertia * w0, 0.5 * w0 @ (inertia * w0)
    _free(qpos, qvel, inertia, 2000)
    w = qvel[3:]
    assert np.linalg.norm(w - w0) > 0.5  # it did tumble
    np.testing.assert_allclose(_mat_of(qpos[3:]) @ (inertia * w), L0, rtol=0, atol=1e-11)
    assert 0.5 * w @ (inertia * w) == pytest.approx(E0, rel=1e-10)


def _pair(surface, seed):
    robot = ROBOTS["quadruped"]
    rng = np.random.default_rng(seed)
    n = np.asarray(surface.normal)
    p0 = np.asarray(surface.origin) + np.asarray(surface.start_offset) + 0.3 * n
    state = BodyState(
        surface.frame @ so3.exp(rng.uniform(-0.1, 0.1, 3)),
        rng.uniform(-0.5, 0.5, 3),
        p0,
        rng.uniform(-0.3, 0.3, 3),
    )
    feet = p0 + robot.hip_array @ surface.frame.T - 0.3 * n
    pair = (
        SRBFidelity(robot, surface, route="compiled"),
        SRBFidelity(robot, surface, route="mujoco"),
    )
    for f in pair:
        f.reset(state, feet)
    forces = np.tile(n * robot.mass * 9.81 / 4, (4, 1)) + rng.uniform(-20, 20, (4, 3))
    push = np.r_[rng.uniform(-60, 60, 3), rng.uniform(-3, 3, 3)]
    return pair, forces, push


@pytest.mark.parametrize("surface", [GROUND, WALL], ids=["ground", "wall"])
@pytest.mark.parametrize("seed", range(4))
def test_one_period_equals_mj_step_to_rounding(surface, seed):
    """The same state to rounding after 25 RK4 steps with feet forces and a push."""
    (compiled, stepped), forces, push = _pair(surface, seed)
    contact = np.ones(4, bool)
    assert compiled.simulate(forces, contact, None, push, 25)
    assert stepped.simulate(forces, contact, None, push, 25)
    a, b = compiled.data, stepped.data
    np.testing.assert_allclose(a.qpos, b.qpos, rtol=0, atol=1e-13)
    np.testing.assert_allclose(a.qvel, b.qvel, rtol=0, atol=1e-13)
    assert a.time == pytest.approx(b.time, abs=1e-12) and a.time == pytest.approx(0.025)
    assert np.all(b.xfrc_applied == 0.0) and np.all(a.xfrc_applied == 0.0)


def test_a_trunk_at_the_floor_is_stepped_by_mujoco_with_its_contact():
    """Lying on the floor, the period goes to mj_step whole: the same state as that route, and
    the floor holds the body up."""
    robot = ROBOTS["quadruped"]
    half_height = 0.5 * robot.body_size[2]
    state = BodyState(np.eye(3), np.zeros(3), np.array([0.0, 0.0, half_height]), np.zeros(3))
    feet = state.p + robot.hip_array - np.array([0.0, 0.0, half_height])
    qpos, qvel = np.r_[state.p, 1.0, 0.0, 0.0, 0.0], np.zeros(6)
    zero, floor = np.zeros(3), np.array([[0.0, 0.0, 1.0, 0.0]])
    touched = srb_physics.srb_period(
        qpos,
        qvel,
        zero,
        zero,
        zero,
        robot.mass,
        np.array(robot.inertia),
        np.array([0.0, 0.0, -9.81]),
        H,
        25,
        0.5 * np.array(robot.body_size),
        floor,
    )
    assert touched == (srb_physics.TOUCHED, 0)
    compiled, stepped = SRBFidelity(robot, GROUND), SRBFidelity(robot, GROUND, route="mujoco")
    for f in (compiled, stepped):
        f.reset(state, feet)
        for _ in range(8):  # no leg forces: the body rests on its box
            assert f.simulate(np.zeros((4, 3)), np.ones(4, bool), None, np.zeros(6), 25)
    np.testing.assert_array_equal(compiled.data.qpos, stepped.data.qpos)
    np.testing.assert_array_equal(compiled.data.qvel, stepped.data.qvel)
    assert compiled.data.qpos[2] > half_height - 0.01  # resting, not fallen through


def test_a_state_that_blows_up_ends_the_period_on_both_routes():
    (compiled, stepped), _, _ = _pair(GROUND, 0)
    huge = np.full((4, 3), 1e14)
    for f in (compiled, stepped):
        assert not f.simulate(huge, np.ones(4, bool), None, np.zeros(6), 25)


def test_a_route_that_does_not_exist_is_refused():
    f = SRBFidelity(ROBOTS["quadruped"], GROUND)
    with pytest.raises(ValueError, match=r"unknown SRB route 'c'; valid: \['compiled', 'mujoco'\]"):
        f.route = "c"
    assert f.route == "compiled"


def test_closed_loop_episodes_match_across_the_two_routes():
    """The NMPC trotting under pushes: the two routes stay together to rounding over 2 s
    (the feedback keeps the differences from growing)."""
    runs = []
    for route in ("compiled", "mujoco"):
        env = gym.make(
            "so3loco/QuadrupedSRB-v0",
            action_mode="residual",
            command=(1.0, 0.0, 0.0),
            push_force=(0.0, 80.0),
        )
        env.unwrapped.fidelity.route = route
        env.reset(seed=5)
        p = []
        for _ in range(80):
            _, _, term, _, _ = env.step(np.zeros(12))
            assert not term
            p.append(env.unwrapped.state.p.copy())
        runs.append(np.array(p))
    np.testing.assert_allclose(runs[0], runs[1], rtol=0, atol=1e-12)


def test_reach_violations_count_stance_feet_beyond_the_leg():
    robot = ROBOTS["quadruped"]
    f = SRBFidelity(robot, GROUND)
    state = BodyState(np.eye(3), np.zeros(3), np.array([0.0, 0.0, 0.3]), np.zeros(3))
    feet = state.p + robot.hip_array - np.array([0.0, 0.0, 0.3])
    feet[0, 0] += robot.leg_length + 0.5  # far beyond its hip
    feet[1, 0] += robot.leg_length + 0.5
    f.reset(state, feet)
    assert f.reach_violations(state, np.ones(4, bool)) == 2
    assert f.reach_violations(state, np.array([True, False, True, True])) == 1  # swing: free
    # turned and moved: the hips go with the body
    rng = np.random.default_rng(2)
    for _ in range(50):
        turned = BodyState(
            so3.exp(rng.normal(0, 1, 3)), np.zeros(3), rng.normal(0, 0.3, 3), np.zeros(3)
        )
        feet = turned.p + rng.normal(0.0, 0.5, (4, 3))
        contact = rng.random(4) < 0.7
        f.reset(turned, feet)
        dist = np.linalg.norm(feet - (turned.p + robot.hip_array @ turned.R.T), axis=1)
        expected = np.count_nonzero(contact & (dist > robot.leg_length + 1e-9))
        assert f.reach_violations(turned, contact) == expected


def test_sync_scene_draws_stance_feet_on_footholds_and_swing_feet_on_their_path():
    env = gym.make("so3loco/QuadrupedSRB-v0", action_mode="residual", command=(1.0, 0.0, 0.0))
    env.reset(seed=0)
    for _ in range(6):  # into a trot's swing
        env.step(np.zeros(12))
    u = env.unwrapped
    fid = u.fidelity
    contact = u.loop.contact
    fid.sync_scene(contact, u.swing)
    assert contact.any() and not contact.all()
    p_swing, _ = u.swing.reference(fid.time)
    for i, mocap in enumerate(fid._feet):
        expected = fid.feet()[i] if contact[i] else p_swing[i]
        np.testing.assert_allclose(fid.data.mocap_pos[mocap], expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fid.data.xpos[_trunk_of(fid)], u.state.p, rtol=0, atol=1e-12)


def test_srb_episodes_do_not_depend_on_when_the_swing_feet_are_aimed():
    """The SRB's swing plan is only drawn: aimed every step or only when asked, the episode
    is the same to the bit, and asking gives the plan of the state then."""
    runs = []
    for eager in (False, True):
        env = gym.make("so3loco/QuadrupedSRB-v0", action_mode="residual", command=(1.0, 0.0, 0.3))
        u = env.unwrapped
        if eager:
            u.fidelity.follows_swing = True  # this instance aims them every step
        env.reset(seed=1)
        rng = np.random.default_rng(0)
        out = []
        for _ in range(40):
            obs, reward, *_ = env.step(rng.uniform(-0.3, 0.3, 12))
            out.append(np.append(obs, reward))
        runs.append(np.array(out))
        swing = ~u.loop.contact
        assert swing.any() and u.loop.swing_stale != eager
        if not eager:
            target = u.swing.target[swing].copy()  # aimed now, from this state
            u.loop.aim_swing()
            np.testing.assert_array_equal(u.swing.target[swing], target)
    np.testing.assert_array_equal(runs[0], runs[1])


def test_a_frame_s_scene_has_the_trunk_where_it_is_so_the_follow_camera_tracks_it():
    """MuJoCo's tracking camera follows the body's subtree COM: the scene of a frame has it
    at the trunk's position now, not at the start (the SRB's period is stepped outside
    ``mj_step``)."""
    import mujoco

    env = gym.make("so3loco/QuadrupedSRB-v0", action_mode="residual", command=(1.5, 0.0, 0.0))
    env.reset(seed=0)
    for _ in range(40):
        env.step(np.zeros(12, np.float32))
    u = env.unwrapped
    u.fidelity.sync_scene(u.loop.contact, u.swing)
    trunk = mujoco.mj_name2id(u.fidelity.model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    assert u.state.p[0] > 1.0  # it walked away from the start
    np.testing.assert_allclose(u.fidelity.data.subtree_com[trunk], u.state.p, atol=1e-9)
