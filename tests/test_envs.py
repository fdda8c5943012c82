import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from so3loco.envs import ENV_IDS, LeggedEnv, rewards

ALL = list(ENV_IDS)


@pytest.mark.parametrize("env_id", ALL)
@pytest.mark.parametrize("mode", ["grf", "residual"])
def test_check_env(env_id, mode):
    """Gymnasium's checker in both action modes, expert labels on: info is deterministic."""
    kwargs = {} if "Backflip" in env_id else dict(command=None)
    env = gym.make(env_id, action_mode=mode, expert_labels=True, **kwargs)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_timings_are_reported_only_when_asked():
    env = gym.make("so3loco/QuadrupedSRB-v0", action_mode="residual", report_timing=True)
    env.reset(seed=0)
    info = env.step(np.zeros(12))[-1]
    assert info["mpc"]["solve_ms"] > 0
    plain = gym.make("so3loco/QuadrupedSRB-v0", action_mode="residual")
    plain.reset(seed=0)
    assert "solve_ms" not in plain.step(np.zeros(12))[-1]["mpc"]


@pytest.mark.forks
@pytest.mark.parametrize("env_id", ["so3loco/QuadrupedSRB-v0", "so3loco/QuadrupedWall-v0"])
@pytest.mark.parametrize("copy_with", ["pickle", "deepcopy"])
def test_envs_copy_before_and_after_reset_and_render(env_id, copy_with):
    import copy
    import pickle

    def clone(e):
        return pickle.loads(pickle.dumps(e)) if copy_with == "pickle" else copy.deepcopy(e)

    env = gym.make(env_id, action_mode="residual", render_mode="rgb_array")
    fresh = clone(env)  # before reset
    env.reset(seed=3)
    fresh.reset(seed=3)
    for _ in range(3):
        env.step(np.zeros(env.action_space.shape))
        fresh.step(np.zeros(env.action_space.shape))
    env.render()
    twin = clone(env)  # after reset and render: the same episode from here on
    zero = np.zeros(env.action_space.shape)
    for _ in range(10):
        a, b, c = env.step(zero)[0], twin.step(zero)[0], fresh.step(zero)[0]
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)
    assert twin.render().shape == env.render().shape


@pytest.mark.parametrize("env_id", ALL)
@pytest.mark.parametrize("mode", ["grf", "residual"])
def test_smoke_shapes_no_nan_and_reward_sum(env_id, mode):
    env = gym.make(env_id, action_mode=mode, expert_labels=True)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert "expert_action" in info and "expert_mpc" in info and "mpc" not in info
    for _ in range(10):
        action = info["expert_action"] if mode == "grf" else env.action_space.sample() * 0.1
        obs, reward, terminated, truncated, info = env.step(action)
        # info["mpc"] describes the solve that acted: only the residual mode has one
        assert ("mpc" in info) == (mode == "residual")
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        assert not truncated
        terms = sum(info[f"reward_{k}"] for k in rewards.WEIGHTS)
        assert reward == pytest.approx(terms, abs=1e-12)
        if terminated:
            break
    env.close()


def test_expert_label_reproduces_the_nmpc_forces():
    env = gym.make(
        "so3loco/QuadrupedSRB-v0", action_mode="grf", expert_labels=True, command=(1.0, 0.0, 0.0)
    )
    _, info = env.reset(seed=1)
    u = env.unwrapped
    for _ in range(20):
        u0 = u.loop.solution.u0
        forces = u.forces_from_action(info["expert_action"])
        np.testing.assert_allclose(forces, u0, rtol=0, atol=1e-6 * u.robot.f_max)
        _, _, term, _, info = env.step(info["expert_action"])
        assert not term


def test_residual_zero_action_is_the_nmpc():
    env = gym.make("so3loco/QuadrupedSRB-v0", action_mode="residual", command=(1.0, 0.0, 0.0))
    env.reset(seed=2)
    u = env.unwrapped
    forces = u.forces_from_action(np.zeros(12))
    np.testing.assert_allclose(forces, u.loop.solution.u0, rtol=0, atol=1e-9)
    # a residual moves the forces, then the projection keeps swing legs at zero
    pushed = u.forces_from_action(np.ones(12))
    assert np.all(pushed[~u.loop.contact] == 0.0)
    assert not np.allclose(pushed, forces)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(gait="moonwalk"), ValueError, "valid gaits"),
        (dict(gait=3), TypeError, "gait"),
        (dict(action_mode="torque"), ValueError, r"action_mode 'torque'; valid: \['grf'"),
        (dict(render_mode="human"), ValueError, "render_mode 'human'; valid"),
        (dict(surface="ceiling"), ValueError, "surface 'ceiling'; valid"),
        (dict(robot=4), TypeError, "robot"),
        (dict(push_force=(50, 10)), ValueError, "push_force"),
        (dict(push_force="10"), TypeError, "push_force"),
        (dict(push_interval="1"), TypeError, "push_interval"),
        (dict(push_duration=2.0), ValueError, "push_duration"),
        (dict(command=(np.nan, 0, 0)), ValueError, "command"),
        (dict(command="100"), TypeError, r"command must be 3 numbers \(vx, vy, yaw_rate\)"),
        (dict(command=1.0), TypeError, "command"),
        (dict(command=(1.0, 0.0)), TypeError, "command"),
        (dict(gait="stand", command=(1.0, 0, 0)), ValueError, "never lifts"),
        (dict(vx_range=1.0), TypeError, "vx_range"),
        (dict(yaw_rate_range=(1.0, -1.0)), ValueError, "yaw_rate_range"),
        (dict(residual_scale="0.2"), TypeError, "residual_scale"),
        (dict(residual_scale=[0.2]), TypeError, "residual_scale"),
        (dict(residual_scale=-1.0), ValueError, "residual_scale"),
        (dict(expert_labels="no"), TypeError, "expert_labels"),
        (dict(physics_dt=0.1), ValueError, "physics_dt"),
        (dict(physics_dt=7e-4), ValueError, "physics_dt"),
        (dict(physics_dt=0.0), ValueError, "physics_dt"),
        (dict(latency_steps=np.nan), ValueError, "latency_steps"),
        (dict(latency_steps=2.5), ValueError, "latency_steps"),
        (dict(mass_scale=(0.0, 1.0)), ValueError, "mass_scale"),
        (dict(mass_scale="12"), TypeError, "mass_scale"),
        (dict(obs_noise=-1.0), ValueError, "obs_noise"),
        (dict(foothold_hip="predicted"), ValueError, r"valid: \['commanded', 'measured'\]"),
        (dict(controller_config="fast"), TypeError, "NMPCConfig"),
        (dict(controller="lqr"), ValueError, "valid controllers"),
        (dict(residual_scale=np.inf), ValueError, "residual_scale"),
        (dict(foothold_hip=3), TypeError, r"foothold_hip must be a name, one of .*got 3 \(int\)"),
        (dict(height=8), ValueError, "height"),
        (dict(width=5000), ValueError, "width"),
        (dict(camera="drone"), ValueError, "camera 'drone'"),
        (dict(render_mode=3), TypeError, r"render_mode must be a name, .*got 3 \(int\)"),
        (dict(surface=3), TypeError, "surface must be a name"),
        (dict(terrain=["rough"]), TypeError, "terrain must be a name"),
    ],
)
def test_bad_kwargs_raise(kwargs, error, match):
    with pytest.raises(error, match=match):
        LeggedEnv(**kwargs)


def test_non_finite_or_misshaped_action_raises_and_changes_nothing():
    env = gym.make("so3loco/QuadrupedSRB-v0")
    env.reset(seed=0)
    u = env.unwrapped
    before = (u.state.p.copy(), u.loop.t, u.fidelity.data.qpos.copy())
    bad = np.zeros(12)
    bad[3] = np.inf
    with pytest.raises(ValueError, match="finite"):
        env.step(bad)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(5))
    np.testing.assert_array_equal(before[0], u.state.p)
    assert before[1] == u.loop.t
    np.testing.assert_array_equal(before[2], u.fidelity.data.qpos)


def test_fall_terminates_with_reason():
    env = gym.make("so3loco/QuadrupedSRB-v0", action_mode="grf")
    env.reset(seed=0)
    # minimum normal force on every leg (zero on the ground): the body falls freely, level,
    # and ends below 0.4 of its height h after sqrt(2 · 0.6 h / g) = 0.19 s: the 8th step
    steps, term = 0, False
    while not term and steps < 200:
        _, _, term, _, info = env.step(-np.ones(12, dtype=np.float32))
        steps += 1
    assert term and info["fall_reason"] == "height_low"
    assert steps == int(np.ceil(np.sqrt(2 * 0.6 * 0.3 / 9.81) / 0.025))


def test_seeded_episodes_repeat():
    def run(seed):
        env = gym.make("so3loco/QuadrupedSRB-v0", action_mode="residual", push_force=(0, 100))
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(30):
            obs, *_ = env.step(np.zeros(12))
            out.append(obs)
        return np.array(out)

    np.testing.assert_array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))


@pytest.mark.forks
def test_render_rgb_array():
    env = gym.make("so3loco/QuadrupedWallSRB-v0", render_mode="rgb_array")
    env.reset(seed=0)
    try:
        frame = env.render()
    except Exception as exc:  # no offscreen GL on this machine
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    assert frame.std() > 1.0  # not a blank image
    env.close()


def test_srb_physics_blow_up_ends_the_episode_with_a_reason():
    env = gym.make("so3loco/QuadrupedSRB-v0", action_mode="residual", command=(0.5, 0, 0))
    env.reset(seed=0)
    env.unwrapped.fidelity.data.qvel[:] = 1e12
    _, reward, terminated, _, info = env.step(np.zeros(12))
    assert terminated and info["fall_reason"] == "nonfinite" and np.isfinite(reward)


def test_the_manual_is_the_class_docstring_and_lists_every_argument():
    import inspect

    doc = LeggedEnv.__doc__
    assert "## Arguments" in doc and "## Observation space" in doc
    names = [n for n in inspect.signature(LeggedEnv.__init__).parameters if n != "self"]
    # the randomization fields share one row ("mass_scale …"), named in its text
    missing = [n for n in names if n not in doc]
    assert not missing, missing


@pytest.mark.forks
def test_frames_have_the_asked_size_and_show_motion():
    env = gym.make(
        "so3loco/QuadrupedSRB-v0",
        render_mode="rgb_array",
        action_mode="residual",
        command=(1.5, 0.0, 0.0),
        width=320,
        height=240,
    )
    env.reset(seed=0)
    first = env.render().astype(float)
    assert first.shape == (240, 320, 3)
    for _ in range(40):  # 1 s at 1.5 m/s: the checker floor moves under the followed robot
        env.step(np.zeros(12))
    assert np.mean(np.abs(env.render().astype(float) - first)) > 2.0
    with pytest.raises(ValueError, match="camera"):
        LeggedEnv(camera="drone")
    with pytest.raises(ValueError, match="width"):
        LeggedEnv(width=10_000)
    fixed = gym.make("so3loco/QuadrupedSRB-v0", render_mode="rgb_array", camera="fixed")
    fixed.reset(seed=0)
    assert fixed.render().shape == (480, 640, 3)


def test_the_wall_ids_use_the_wall_gait_and_command_ranges():
    from so3loco.envs.registry import COMMAND_RANGES

    for env_id in ("so3loco/QuadrupedWallSRB-v0", "so3loco/QuadrupedWall-v0"):
        u = gym.make(env_id).unwrapped
        assert (u.gait.t_stance, u.gait.t_swing) == (0.25, 0.15)  # section V-C's trot
        vx, vy, yaw = COMMAND_RANGES["quadruped_wall"]
        assert u.commands.ranges == (vx, vy, yaw)
    ground = gym.make("so3loco/QuadrupedSRB-v0").unwrapped
    assert (ground.gait.t_stance, ground.gait.t_swing) != (0.25, 0.15)
    assert ground.commands.ranges[0] == COMMAND_RANGES["quadruped"][0]


def test_spaces_are_float32_boxes_of_the_robots_size():
    for env_id, n in (("so3loco/MonopodSRB-v0", 1), ("so3loco/Quintaped-v0", 5)):
        env = gym.make(env_id)
        assert env.action_space.dtype == np.float32 and env.action_space.shape == (3 * n,)
        assert env.observation_space.dtype == np.float32
        assert np.all(env.action_space.low == -1.0) and np.all(env.action_space.high == 1.0)


def test_reset_lifts_only_the_swing_legs():
    u = gym.make("so3loco/QuadrupedSRB-v0", gait="trot", command=(1.0, 0, 0)).unwrapped
    u.reset(seed=0)
    swing = ~u.loop.contact
    assert swing.any() and (~swing).any()
    t = u.loop.t + 1e-3
    lifting = (u.loop.swing.t_lift <= t) & (t < u.loop.swing.t_land)
    np.testing.assert_array_equal(lifting, swing)


def test_the_default_action_modes_zero_action_is_the_expert():
    """A new user's first loop: ``gym.make(id)`` stepped with zeros walks (it fell in 14 steps
    when the default was ``"grf"``, whose zero is no controller)."""
    env = gym.make("so3loco/QuadrupedSRB-v0", command=(1.0, 0.0, 0.0))
    assert env.unwrapped.action_mode == "residual"
    env.reset(seed=0)
    for _ in range(200):
        _, _, terminated, _, _ = env.step(np.zeros(12, np.float32))
        assert not terminated
    assert env.unwrapped.loop.state.p[0] > 3.0  # 5 s at 1 m/s


@pytest.mark.forks
def test_the_srb_frames_draw_each_leg_from_its_hip_to_its_foot():
    env = gym.make("so3loco/QuadrupedSRB-v0", render_mode="rgb_array", command=(1.0, 0.0, 0.0))
    env.reset(seed=0)
    for _ in range(10):
        env.step(np.zeros(12))
    u = env.unwrapped
    frame = env.render()
    segments = u.fidelity.leg_segments()
    state = u.fidelity.read_state()
    np.testing.assert_allclose(segments[:, 0], state.p + u.robot.hip_array @ state.R.T, atol=1e-9)
    stance = u.loop.contact
    np.testing.assert_allclose(segments[stance, 1], u.fidelity.feet()[stance], atol=1e-12)
    # the rods are in the frame: hiding them changes the picture
    u.fidelity.leg_segments = lambda: np.zeros((0, 2, 3))
    assert np.mean(np.abs(env.render().astype(float) - frame.astype(float))) > 0.2
    articulated = gym.make("so3loco/Quadruped-v0").unwrapped
    assert articulated.fidelity.leg_segments().shape == (0, 2, 3)  # its legs are bodies


@pytest.mark.forks
@pytest.mark.parametrize("env_id", ["so3loco/QuadrupedSRB-v0", "so3loco/Quadruped-v0"])
def test_render_before_reset_is_gymnasiums_reset_needed_and_render_works_after(env_id):
    from gymnasium.error import ResetNeeded

    env = gym.make(env_id, render_mode="rgb_array", width=64, height=48)
    with pytest.raises(ResetNeeded, match="reset"):
        env.unwrapped.render()
    env.reset(seed=0)
    assert env.unwrapped.render().shape == (48, 64, 3)
    env.close()
