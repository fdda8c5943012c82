import gymnasium as gym
import mujoco
import numba
import numpy as np
import pytest

from so3loco.controller import GROUND, ROBOTS, BodyState, so3
from so3loco.controller.planner.swing import SwingPlan
from so3loco.envs import LeggedEnv
from so3loco.envs.fidelity.articulated_fidelity import ArticulatedFidelity, LegDesign


def _trunk_of(fidelity) -> int:
    """The trunk's body id, by its name in the model."""
    import mujoco

    return mujoco.mj_name2id(fidelity.model, mujoco.mjtObj.mjOBJ_BODY, "trunk")


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_model_is_generated_from_the_robot(name):
    robot = ROBOTS[name]
    f = ArticulatedFidelity(robot, GROUND)
    m = f.model
    total = m.body_subtreemass[_trunk_of(f)]
    assert total == pytest.approx(robot.mass)
    legs = total - m.body_mass[_trunk_of(f)]
    assert 0 < legs <= 0.1 * total
    assert m.nu == 3 * robot.n_legs and m.njnt == 1 + 3 * robot.n_legs
    assert np.all(m.actuator_ctrllimited) and np.all(m.actuator_ctrlrange[:, 1] > 0)


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_leg_ik_puts_the_feet_on_their_targets(name):
    robot = ROBOTS[name]
    f = ArticulatedFidelity(robot, GROUND)
    rng = np.random.default_rng(0)
    R = so3.exp(rng.normal(size=3) * 0.1)
    p = np.array([0.02, -0.01, f.nominal_height])
    feet = GROUND.project(p + robot.hip_array @ R.T) + rng.uniform(-0.03, 0.03, (robot.n_legs, 3))
    feet = GROUND.project(feet)
    f.reset(BodyState(R, np.zeros(3), p, np.zeros(3)), feet)
    np.testing.assert_allclose(f.feet(), feet, rtol=0, atol=1e-9)


def _foot_forces(f):
    m, d = f.model, f.data
    geoms = [
        mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"foot_{i}") for i in range(f.robot.n_legs)
    ]
    out = np.zeros((len(geoms), 3))
    c6 = np.zeros(6)
    for k in range(d.ncon):
        con = d.contact[k]
        for i, g in enumerate(geoms):
            if g in (con.geom1, con.geom2):
                mujoco.mj_contactForce(m, d, k, c6)
                fw = con.frame.reshape(3, 3).T @ c6[:3]
                out[i] += fw if con.geom2 == g else -fw
    return out


def test_stance_legs_realise_the_commanded_forces():
    robot = ROBOTS["quadruped"]
    f = ArticulatedFidelity(robot, GROUND)
    p = np.array([0.0, 0.0, f.nominal_height])
    feet = GROUND.project(p + robot.hip_array)
    f.reset(BodyState(np.eye(3), np.zeros(3), p, np.zeros(3)), feet)
    contact = np.ones(4, bool)
    swing = SwingPlan(feet, feet, np.zeros(4), np.ones(4), GROUND.normal, 0.05)
    # the weight, unevenly shared, with a forward push on two legs
    F = np.array([[10.0, 0, 80], [10.0, 0, 120], [0, 0, 110], [0, 0, 111.83]])
    for _ in range(8):
        assert f.simulate(F, contact, swing, np.zeros(6), 25)
    real = _foot_forces(f)
    np.testing.assert_allclose(real[:, 2], F[:, 2], rtol=0.1, atol=5.0)
    np.testing.assert_allclose(real[:, 0], F[:, 0], rtol=0, atol=5.0)


def test_randomization_changes_the_model_and_off_changes_nothing():
    env = gym.make(
        "so3loco/Quadruped-v0",
        mass_scale=(1.3, 1.3),
        friction=(0.4, 0.4),
        motor_strength=(0.5, 0.5),
        leg_mass_scale=(2.0, 2.0),
    )
    env.reset(seed=0)
    f = env.unwrapped.fidelity
    mass0, _, fric0, ctrl0 = f.nominal
    assert f.model.body_mass[_trunk_of(f)] == pytest.approx(1.3 * mass0[_trunk_of(f)])
    assert np.all(f.model.geom_friction[f.ground_geoms, 0] == 0.4)
    np.testing.assert_allclose(f.model.actuator_ctrlrange, 0.5 * ctrl0)
    plain = gym.make("so3loco/Quadruped-v0").unwrapped
    plain.reset(seed=0)
    np.testing.assert_array_equal(plain.fidelity.model.body_mass, mass0)
    np.testing.assert_array_equal(plain.fidelity.model.geom_friction, fric0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(robot="quadruped", fidelity="srb", friction=(0.4, 0.5)), "articulated"),
        (dict(robot="quadruped", fidelity="articulated", mass_scale=(1.2, 1.0)), "mass_scale"),
        (dict(robot="quadruped", fidelity="articulated", obs_noise=-1.0), "obs_noise"),
        (dict(robot="quadruped", fidelity="articulated", latency_steps=40), "latency_steps"),
        (
            dict(robot="quadruped", fidelity="cartoon"),
            r"fidelity .cartoon.; valid: \[.articulated., .srb.\]",
        ),
    ],
)
def test_bad_randomization_is_a_clear_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LeggedEnv(**kwargs)


def test_physics_blow_up_ends_the_episode_with_a_reason():
    env = gym.make("so3loco/Quadruped-v0", action_mode="residual", command=(0.5, 0, 0))
    env.reset(seed=0)
    f = env.unwrapped.fidelity
    f.data.qvel[6:] = 1e12  # an impossible joint velocity: MuJoCo's bad-acceleration guard
    _, reward, terminated, truncated, info = env.step(np.zeros(12))
    assert terminated and info["fall_reason"] == "nonfinite"
    assert np.isfinite(reward)


def test_latency_and_noise_are_seeded():
    def run(seed):
        env = gym.make(
            "so3loco/Quadruped-v0",
            action_mode="residual",
            command=(0.5, 0, 0),
            obs_noise=0.01,
            latency_steps=3,
        )
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(10):
            obs, *_ = env.step(np.zeros(12))
            out.append(obs)
        return np.array(out)

    np.testing.assert_array_equal(run(1), run(1))
    assert not np.array_equal(run(1), run(2))


def test_the_articulated_model_is_built_from_its_leg_design():
    """Joints, limits, damping, masses, feet and motors as LegDesign and the robot say."""
    robot = ROBOTS["quadruped"]
    design = LegDesign(damping=0.3, armature=0.02, foot_radius=0.025, torque_limit=0.4)
    fid = ArticulatedFidelity(robot, GROUND, 1e-3, design)
    m = fid.model
    seg = 0.5 * robot.leg_length
    ranges = {"abduct": (-0.8, 0.8), "hip": (-2.0, 2.0), "knee": (-2.7, -0.05)}
    for i in range(robot.n_legs):
        for name, rng in ranges.items():
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{name}_{i}")
            assert m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE and m.jnt_limited[j]
            np.testing.assert_allclose(m.jnt_range[j], rng)
            dof = m.jnt_dofadr[j]
            assert m.dof_damping[dof] == design.damping and m.dof_armature[dof] == design.armature
            a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{name}_{i}")
            tau = design.torque_limit * robot.f_max * robot.leg_length
            np.testing.assert_allclose(m.actuator_ctrlrange[a], (-tau, tau))
        foot = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"foot_{i}")
        assert m.geom_size[foot, 0] == design.foot_radius
        shank = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"shank_{i}")
        np.testing.assert_allclose(m.body_pos[shank], (0.0, 0.0, -seg))
    # the legs carry the leg-mass fraction, and the whole robot weighs the NMPC's m
    trunk = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    assert m.body_mass[trunk] == pytest.approx((1 - design.leg_mass_fraction) * robot.mass)
    assert m.body_subtreemass[trunk] == pytest.approx(robot.mass)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(command=(1.0, 0.0, 0.3), push_force=(0.0, 100.0)),
        dict(action_mode="joint_residual"),
        dict(env_id="so3loco/QuadrupedWall-v0"),
        dict(terrain="stairs", terrain_level=4),
    ],
)
def test_the_compiled_leg_period_is_the_python_loop(kwargs):
    """The leg controller and MuJoCo's step in one compiled call (envs/fidelity/leg_period.py)
    against the Python loop: the same states to 1e-9 over 100 periods (over a relief both run the
    loop: equal exactly)."""
    from so3loco.envs.fidelity import leg_period

    kwargs = dict(kwargs)
    env_id = kwargs.pop("env_id", "so3loco/Quadruped-v0")
    kwargs.setdefault("action_mode", "residual")
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.3, 0.3, (100, 12)).astype(np.float32)
    runs = {}
    for route in ("python", "compiled"):
        env = gym.make(env_id, **kwargs)
        env.reset(seed=4)
        env.unwrapped.fidelity.route = route
        runs[route] = [env.step(a)[0] for a in actions]
    # compiled wherever numba compiles (under NUMBA_DISABLE_JIT=1, as `make mutation` runs,
    # both routes are the Python loop)
    assert leg_period.AVAILABLE == (not numba.config.DISABLE_JIT)
    atol = 0.0 if "terrain" in kwargs else 1e-9
    np.testing.assert_allclose(runs["compiled"], runs["python"], rtol=0, atol=atol)
    with pytest.raises(ValueError, match="route"):
        env.unwrapped.fidelity.route = "fortran"


def _standing(fid, robot):
    S = GROUND.frame
    p = np.array([0.0, 0.0, fid.nominal_height])
    fid.reset(BodyState(S, np.zeros(3), p, np.zeros(3)), GROUND.project(p + robot.hip_array))


def test_the_flip_design_gives_the_whole_robot_the_robots_inertia():
    """MuJoCo's own composite inertia of the trunk's tree (``crb``, about the tree's COM, at
    the standing pose) has the Robot's inertia on its diagonal when the trunk takes the rest;
    the default design gives the trunk the Robot's inertia and the legs add theirs."""
    for name, whole in (("quadruped_flip", True), ("quadruped", False)):
        robot = ROBOTS[name]
        fid = ArticulatedFidelity(robot, GROUND)
        assert fid.design.whole_body_inertia is whole
        _standing(fid, robot)
        diag = fid.data.crb[fid.parts.trunk][:3]
        if whole:
            np.testing.assert_allclose(diag, robot.inertia, rtol=1e-9)
        else:
            np.testing.assert_array_less(robot.inertia, diag)


def test_the_whole_body_rate_is_the_trunks_when_the_legs_turn_with_it_and_not_otherwise():
    robot = ROBOTS["quadruped_flip"]
    fid = ArticulatedFidelity(robot, GROUND)
    _standing(fid, robot)
    d = fid.data
    d.qvel[3:6] = [0.4, -9.0, 0.7]  # the trunk turns, every joint at rest: a rigid robot
    trunk = fid.read_state()
    np.testing.assert_allclose(fid.read_state(whole_body=True).w, trunk.w, rtol=1e-9)
    d.qvel[6:] = 5.0  # the legs swing relative to the trunk: the whole robot's rate differs
    assert np.linalg.norm(fid.read_state(whole_body=True).w - trunk.w) > 0.1
    np.testing.assert_array_equal(fid.read_state().w, trunk.w)


@pytest.mark.parametrize("route", ["compiled", "python"])
def test_the_leg_controller_counts_the_steps_it_asks_a_motor_past_its_limit(route):
    counts = []
    for strength in ((0.1, 0.1), None):
        kwargs = {} if strength is None else dict(motor_strength=strength)
        env = gym.make("so3loco/Quadruped-v0", **kwargs)
        env.unwrapped.fidelity.route = route
        env.reset(seed=0)
        for _ in range(8):
            env.step(np.zeros(env.action_space.shape))
        counts.append(env.unwrapped.fidelity.saturated_steps)
        env.reset(seed=0)
        assert env.unwrapped.fidelity.saturated_steps == 0  # the count is the episode's
    weak, nominal = counts
    assert weak > 100 and nominal == 0
