"""Every env option does what it says, measured against physics or a twin with the same seed.

The SRB body's linear momentum obeys m Δv = (Σ f + F_push + m g) Δt exactly over a period of
constant forces (RK4 integrates a constant acceleration without error), so pushes, latency
and the payload are checked to rounding, not by a loose behaviour threshold.
"""

import gymnasium as gym
import numpy as np
import pytest

import so3loco.envs  # noqa: F401
from so3loco.controller import ROBOTS, so3
from so3loco.envs import rewards
from so3loco.envs.termination import FALL_REASONS, fall_reason

DT = 0.025
G = np.array([0.0, 0.0, -9.81])


def _trunk_of(fidelity) -> int:
    """The trunk's body id, by its name in the model."""
    import mujoco

    return mujoco.mj_name2id(fidelity.model, mujoco.mjtObj.mjOBJ_BODY, "trunk")


def _legs_of(fidelity) -> list[int]:
    """The legs' link bodies (thigh and shank of each leg), by their names in the model."""

    m = fidelity.model
    names = [m.body(i).name for i in range(m.nbody)]
    return [i for i, n in enumerate(names) if n.startswith(("thigh_", "shank_"))]


def _make(**kwargs):
    kwargs.setdefault("gait", "stand")
    kwargs.setdefault("command", (0.0, 0.0, 0.0))
    return gym.make("so3loco/QuadrupedSRB-v0", action_mode="grf", **kwargs).unwrapped


def _dv(env, action):
    v0 = env.state.v.copy()
    _, _, term, _, info = env.step(action)
    assert not term
    return env.state.v - v0, info


def test_a_push_changes_the_velocity_by_its_impulse_against_a_push_free_twin():
    mass = ROBOTS["quadruped"].mass
    pushed = _make(push_force=(60.0, 60.0), push_interval=DT, push_duration=DT)
    free = _make()
    action = np.full(12, 0.0, dtype=np.float32)
    pushed.reset(seed=3)
    free.reset(seed=3)
    np.testing.assert_array_equal(pushed.state.v, free.state.v)
    dv_p, info_p = _dv(pushed, action)  # t = 0: the first push starts at t = interval
    dv_f, info_f = _dv(free, action)
    np.testing.assert_allclose(dv_p, dv_f, rtol=0, atol=1e-12)
    dv_p, info_p = _dv(pushed, action)
    dv_f, info_f = _dv(free, action)
    push = info_p["push_force"]
    assert np.linalg.norm(push) == pytest.approx(60.0)
    np.testing.assert_array_equal(info_p["forces"], info_f["forces"])
    np.testing.assert_allclose(dv_p - dv_f, push * DT / mass, rtol=1e-9, atol=1e-12)
    # and each twin obeys m Δv = (Σ f + F + m g) Δt
    for dv, info in ((dv_p, info_p), (dv_f, info_f)):
        total = info["forces"].sum(axis=0) + info["push_force"]
        np.testing.assert_allclose(dv, (total / mass + G) * DT, rtol=1e-9, atol=1e-12)


def test_latency_holds_the_last_periods_forces_for_that_many_physics_steps():
    mass = ROBOTS["quadruped"].mass
    steps = 7
    late = _make(latency_steps=steps)
    now = _make()
    late.reset(seed=0)
    now.reset(seed=0)
    a = np.tile(np.array([0.1, 0.0, 0.2], dtype=np.float32), 4)
    b = np.tile(np.array([-0.1, 0.2, -0.4], dtype=np.float32), 4)
    dv_late, info_late = _dv(late, a)
    dv_now, info_now = _dv(now, a)
    f_a = info_now["forces"].sum(axis=0)
    # first period: zero forces (nothing came before) for `steps` ms, then a's
    np.testing.assert_allclose(dv_late - dv_now, -f_a * steps * 1e-3 / mass, rtol=0, atol=1e-12)
    dv_late, _ = _dv(late, b)
    dv_now, info_now = _dv(now, b)
    f_b = info_now["forces"].sum(axis=0)
    np.testing.assert_allclose(
        dv_late - dv_now, (f_a - f_b) * steps * 1e-3 / mass, rtol=0, atol=1e-10
    )


@pytest.mark.parametrize("scale", [0.05, 0.2, 0.5])
def test_residual_scale_scales_the_residual_force(scale):
    env = gym.make(
        "so3loco/QuadrupedSRB-v0", action_mode="residual", gait="stand", residual_scale=scale
    ).unwrapped
    env.reset(seed=0)
    base = env.forces_from_action(np.zeros(12))
    a = np.tile([0.0, 0.0, 0.3], 4)  # more push along the normal: stays inside the pyramid
    extra = env.forces_from_action(a) - base
    f_max = ROBOTS["quadruped"].f_max
    np.testing.assert_allclose(
        extra, np.tile([0.0, 0.0, scale * f_max * 0.3], (4, 1)), rtol=0, atol=1e-9
    )


def test_the_payload_scales_the_simulated_mass_not_the_controllers():
    mass = ROBOTS["quadruped"].mass
    env = _make(mass_scale=(1.5, 1.5))
    env.reset(seed=0)
    dv, info = _dv(env, np.tile(np.array([0.0, 0.0, 0.5], dtype=np.float32), 4))
    total = info["forces"].sum(axis=0)
    np.testing.assert_allclose(dv, (total / (1.5 * mass) + G) * DT, rtol=1e-9)
    assert env.controller.robot.mass == mass


def test_articulated_randomization_sets_each_field_and_resets_to_nominal():
    kwargs = dict(gait="stand", command=(0.0, 0.0, 0.0))
    plain = gym.make("so3loco/Quadruped-v0", **kwargs).unwrapped
    plain.reset(seed=0)
    m0 = plain.fidelity.model
    env = gym.make(
        "so3loco/Quadruped-v0",
        mass_scale=(1.3, 1.3),
        leg_mass_scale=(0.5, 0.5),
        friction=(0.4, 0.4),
        motor_strength=(0.7, 0.7),
        **kwargs,
    ).unwrapped
    env.reset(seed=0)
    fid = env.fidelity
    m = fid.model
    np.testing.assert_allclose(m.body_mass[_trunk_of(fid)], 1.3 * m0.body_mass[_trunk_of(fid)])
    np.testing.assert_allclose(
        m.body_inertia[_trunk_of(fid)], 1.3 * m0.body_inertia[_trunk_of(fid)]
    )
    np.testing.assert_allclose(m.body_mass[_legs_of(fid)], 0.5 * m0.body_mass[_legs_of(fid)])
    np.testing.assert_allclose(m.body_inertia[_legs_of(fid)], 0.5 * m0.body_inertia[_legs_of(fid)])
    np.testing.assert_allclose(m.geom_friction[fid.ground_geoms, 0], 0.4)
    joints = fid._act.ravel()
    np.testing.assert_allclose(m.actuator_ctrlrange[joints], 0.7 * m0.actuator_ctrlrange[joints])
    # a range is sampled inside it per episode, from the nominal model each time
    wide = gym.make("so3loco/Quadruped-v0", mass_scale=(1.1, 1.4), **kwargs).unwrapped
    trunk = _trunk_of(wide.fidelity)
    seen = []
    for seed in range(4):
        wide.reset(seed=seed)
        seen.append(wide.fidelity.model.body_mass[trunk] / m0.body_mass[trunk])
    assert all(1.1 <= s <= 1.4 for s in seen) and len(set(np.round(seen, 12))) == 4


def test_observation_noise_has_the_asked_standard_deviation():
    sigma = 0.05
    diffs = []
    for seed in range(20):
        noisy = _make(obs_noise=sigma)
        clean = _make()
        diffs.append(noisy.reset(seed=seed)[0] - clean.reset(seed=seed)[0])
    diffs = np.concatenate(diffs)
    assert np.std(diffs) == pytest.approx(sigma, rel=0.1)
    assert abs(np.mean(diffs)) < 3 * sigma / np.sqrt(diffs.size)


@pytest.mark.parametrize("env_id", ["so3loco/QuadrupedSRB-v0", "so3loco/QuadrupedWallSRB-v0"])
def test_each_observation_block_is_the_state_it_names(env_id):
    env = gym.make(env_id, action_mode="residual", command=(0.3, 0.05, 0.0)).unwrapped
    env.reset(seed=1)
    for _ in range(7):
        obs, *_ = env.step(np.zeros(12))
    s, S, lay = env.state, env.surface.frame, env.obs_layout

    def block(name):
        return obs[lay[name]].astype(float)

    f32 = dict(rtol=0, atol=1e-6)
    np.testing.assert_allclose(block("orientation"), (S.T @ s.R).ravel(), **f32)
    np.testing.assert_allclose(block("ang_vel"), s.w, **f32)
    np.testing.assert_allclose(block("lin_vel"), s.R.T @ s.v, **f32)
    np.testing.assert_allclose(block("height"), [env.surface.height(s.p)], **f32)
    np.testing.assert_allclose(block("command"), [0.3, 0.05, 0.0], **f32)
    R_d = env.loop.tracking()[0]
    np.testing.assert_allclose(block("orient_error"), so3.log(R_d.T @ s.R), **f32)
    np.testing.assert_allclose(block("pos_error"), s.R.T @ (s.p - env.loop.anchor.p), **f32)
    np.testing.assert_allclose(block("feet"), ((env.loop.feet - s.p) @ s.R).ravel(), **f32)
    np.testing.assert_array_equal(block("contact"), env.loop.contact.astype(float))
    phase = 2 * np.pi * (env.loop.clock / env.gait.period % 1.0)
    np.testing.assert_allclose(block("phase"), [np.sin(phase), np.cos(phase)], **f32)
    assert sum(sl.stop - sl.start for sl in lay.values()) == obs.size


def test_reward_terms_have_their_signs_weights_and_widths():
    w = 9.81 * 10.0
    perfect = rewards.reward_terms(
        np.ones(3), np.ones(3), np.zeros(3), 0.3, 0.3, np.zeros((4, 3)), w
    )
    assert perfect == {k: rewards.WEIGHTS[k] * (0.0 if k == "force" else 1.0) for k in perfect}
    assert rewards.WEIGHTS["force"] < 0 < min(v for k, v in rewards.WEIGHTS.items() if k != "force")
    off = rewards.reward_terms(
        np.array([1.5, 0.0, 0.0]),
        np.array([1.0, 0.0, 0.0]),
        np.array([0.0, 0.2, 0.0]),
        0.25,
        0.3,
        np.full((4, 3), 10.0),
        w,
    )
    W = rewards.WEIGHTS
    assert off["velocity"] == pytest.approx(W["velocity"] * np.exp(-0.25 / 0.25), rel=1e-12)
    assert off["orientation"] == pytest.approx(W["orientation"] * np.exp(-0.04 / 0.1), rel=1e-12)
    assert off["height"] == pytest.approx(W["height"] * np.exp(-0.0025 / 0.005), rel=1e-12)
    assert off["force"] == pytest.approx(W["force"] * 12 * 100.0 / w**2, rel=1e-12)
    assert off["alive"] == W["alive"]


def test_the_step_reward_is_the_sum_of_the_reported_terms():
    env = gym.make("so3loco/QuadrupedSRB-v0", action_mode="residual", command=(1.0, 0, 0))
    env.reset(seed=0)
    for _ in range(5):
        _, reward, _, _, info = env.step(np.zeros(12))
        terms = {k: v for k, v in info.items() if k.startswith("reward_")}
        assert set(terms) == {f"reward_{k}" for k in rewards.WEIGHTS}
        assert reward == pytest.approx(sum(terms.values()), rel=1e-12)
        weight = env.unwrapped.robot.mass * 9.81
        force = rewards.WEIGHTS["force"] * np.sum(info["forces"] ** 2) / weight**2
        assert terms["reward_force"] == pytest.approx(force, rel=1e-12, abs=0)


def _reason(env, p=None, R=None, v=None):
    """The fall reason of the env's state with ``p``, ``R`` or ``v`` replaced (then put back)."""
    s = env.state
    env.loop.state = type(s)(
        R=s.R if R is None else R, w=s.w, p=s.p if p is None else p, v=s.v if v is None else v
    )
    try:
        forces = np.zeros((env.robot.n_legs, 3))
        code, _, _ = env._summarize(forces)  # what the step uses: the compiled summary
        reason = None if code < 0 else FALL_REASONS[code]
        assert reason == fall_reason(
            env.state,
            env.terrain,
            env.loop.height,
            env.loop.anchor.p,
            env.robot.leg_length,
            env.loop.tracking()[0],
        )
        return reason
    finally:
        env.loop.state = s


@pytest.mark.parametrize("env_id", ["so3loco/QuadrupedSRB-v0", "so3loco/QuadrupedWallSRB-v0"])
def test_each_fall_reason_is_told_on_each_surface(env_id):
    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    surf, h = env.surface, env.loop.height
    n, t1 = surf.normal, surf.frame[:, 0]
    base = env.state.p - surf.height(env.state.p) * n  # the point of the surface below the COM
    assert _reason(env) is None
    assert _reason(env, p=base + 0.3 * h * n) == "height_low"
    assert _reason(env, p=base + (h + env.robot.leg_length + 0.05) * n) == "detached"
    assert _reason(env, p=base + (h + env.robot.leg_length - 0.05) * n) is None
    R_d = env.loop.tracking()[0]
    tilt = so3.exp(np.radians(60.5) * t1) @ R_d  # the up axis 60.5° from the desired one
    assert _reason(env, p=base + h * n, R=tilt) == "tilted"
    assert _reason(env, R=so3.exp(np.radians(59.5) * t1) @ R_d) is None
    assert _reason(env, v=np.array([np.nan, 0.0, 0.0])) == "nonfinite"
    if surf.normal[2] < 0.5:  # on the wall the body can reach the floor at a normal height
        low = env.state.p.copy()
        low[2] = 0.3 * h
        assert _reason(env, p=low + 0.0 * n) == "floor"


def test_a_negative_push_force_is_refused():
    from so3loco.envs.task.pushes import PushSchedule

    assert PushSchedule((0.0, 10.0), 1.0, 0.1).force_range == (0.0, 10.0)
    with pytest.raises(ValueError, match="push_force"):
        PushSchedule((-5.0, 10.0), 1.0, 0.1)


def test_latency_steps_given_as_a_whole_float_is_stored_as_an_int():
    from so3loco.envs.task.randomization import Randomization

    r = Randomization(latency_steps=2.0)
    assert r.latency_steps == 2 and type(r.latency_steps) is int


def test_a_rotation_matrix_as_the_start_orientation_is_taken_as_is():
    env = _make()
    tilt = so3.exp(np.array([0.2, -0.1, 0.3]))
    env.reset(seed=0, options={"orientation": tilt})
    np.testing.assert_allclose(env.state.R, env.surface.frame @ tilt, rtol=0, atol=1e-15)


def test_the_start_noise_is_within_its_documented_bounds():
    """Start noise: tilt ≤ 0.02 rad per axis, position ≤ 1 cm, rates and velocity ≤ 0.05."""
    env = _make()
    w, v = [], []
    for seed in range(20):
        env.reset(seed=seed)
        w.append(env.state.w.copy())
        v.append(env.state.v.copy())
    w, v = np.array(w), np.array(v)
    assert np.abs(w).max() <= 0.05 and np.abs(v).max() <= 0.05
    assert w.std() > 0.01 and v.std() > 0.01  # the noise is there


@pytest.mark.parametrize("mode", ["grf", "residual"])
def test_the_action_space_is_float32_in_every_mode(mode):
    env = gym.make("so3loco/QuadrupedSRB-v0", action_mode=mode).unwrapped
    assert env.action_space.dtype == np.float32
    assert env.observation_space.dtype == np.float32


def test_a_bad_argument_is_named_exactly():
    for kwargs, message in (
        (dict(residual_scale=-1.0), "^residual_scale "),
        (dict(render_mode="human"), "^unknown render_mode 'human'"),
    ):
        with pytest.raises(ValueError, match=message):
            so3loco.envs.LeggedEnv(**kwargs)


def test_an_observation_beyond_its_bound_is_clipped_to_it():
    from so3loco.envs.observation import OBS_BOUND as _OBS_BOUND

    env = _make()
    obs, _ = env.reset(seed=0, options={"velocity": (1e6, 0.0, -1e6)})
    assert obs.max() == pytest.approx(_OBS_BOUND) and obs.min() == pytest.approx(-_OBS_BOUND)


def test_a_non_finite_physics_step_ends_the_episode_with_zero_reward_and_observation():
    env = _make()
    env.reset(seed=0)
    env.fidelity.simulate = lambda *args: False  # what a blown-up MuJoCo state reports
    obs, reward, terminated, _, info = env.step(np.zeros(12))
    assert terminated and info["fall_reason"] == "nonfinite"
    assert reward == 0.0 and all(info[f"reward_{k}"] == 0.0 for k in rewards.WEIGHTS)
    np.testing.assert_array_equal(obs, 0.0)


def test_a_steps_info_holds_the_contacts_and_the_expert_solve_that_labelled_it():
    env = gym.make("so3loco/QuadrupedSRB-v0", action_mode="grf", expert_labels=True).unwrapped
    env.reset(seed=0)
    for _ in range(6):  # into a trot's swing: two legs up
        _, _, _, _, info = env.step(np.zeros(12))
    np.testing.assert_array_equal(info["contact"], env.loop.contact)
    assert info["contact"].sum() == 2
    stats = info["expert_mpc"]
    assert stats == env.loop.solution.stats(False)
    assert stats["controller"] == "nmpc" and stats["iterations"] >= 1


@pytest.mark.parametrize(
    ("env_id", "options", "match"),
    [
        ("so3loco/QuadrupedSRB-v0", {"orientation": np.diag([1.0, 1.0, -1.0])}, "det \\+1"),
        ("so3loco/QuadrupedSRB-v0", {"orientation": (1e300, 0.0, 0.0)}, "norm"),
        ("so3loco/QuadrupedBackflipSRB-v0", {"command": (0.5, 0.0, 0.0)}, "maneuver"),
    ],
)
def test_reset_options_no_robot_could_start_from_are_refused_and_change_nothing(
    env_id, options, match
):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)
    again, _ = env.reset(seed=0)
    np.testing.assert_array_equal(again, obs)
