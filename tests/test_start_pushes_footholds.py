"""reset(options=...), torque pushes, and footholds computed in one place."""

import gymnasium as gym
import numpy as np
import pytest

import so3loco.envs  # noqa: F401
from so3loco.controller import GROUND, Command, path_displacement, so3
from so3loco.envs.task.pushes import PushSchedule


def _env(**kwargs):
    kwargs.setdefault("action_mode", "residual")
    return gym.make("so3loco/QuadrupedSRB-v0", **kwargs)


def test_reset_options_set_the_start_and_the_command():
    env = _env()
    obs, info = env.reset(
        seed=3,
        options={
            "orientation": (0.5, 0.0, 0.0),
            "angular_velocity": (0.0, 1.0, 0.0),
            "command": (0.4, 0.1, 0.2),
        },
    )
    u = env.unwrapped
    np.testing.assert_allclose(u.state.R, so3.exp(np.array([0.5, 0.0, 0.0])), rtol=0, atol=1e-9)
    np.testing.assert_allclose(u.state.w, (0.0, 1.0, 0.0), rtol=0, atol=1e-9)
    np.testing.assert_allclose(info["command"], (0.4, 0.1, 0.2))
    # the start is a recovery: the orientation error is the tilt
    assert info["errors"]["orientation"] == pytest.approx(0.5, abs=1e-6)
    # options do not change the random stream: the position noise is the same as without
    p_opt = u.state.p.copy()
    env.reset(seed=3)
    np.testing.assert_allclose(u.state.p, p_opt, rtol=0, atol=1e-12)
    assert not np.allclose(u.state.R, so3.exp(np.array([0.5, 0.0, 0.0])))


@pytest.mark.parametrize(
    "options, match",
    [
        ({"tilt": 1.0}, "valid"),
        ({"orientation": (1.0, 2.0)}, "orientation"),
        ({"orientation": np.ones((3, 3))}, "rotation"),
        ({"command": "100"}, "command"),
        ({"angular_velocity": (np.nan, 0, 0)}, "angular_velocity"),
        ([1, 2], "dict"),
    ],
)
def test_bad_reset_options_raise_and_change_nothing(options, match):
    env = _env()
    env.reset(seed=0)
    before = env.unwrapped.state
    with pytest.raises(ValueError, match=match):
        env.reset(seed=1, options=options)
    assert env.unwrapped.state is before


def test_a_standing_gait_refuses_a_moving_command_option():
    env = _env(gait="stand")
    with pytest.raises(ValueError, match="never lifts"):
        env.reset(seed=0, options={"command": (0.5, 0, 0)})


def test_pushes_at_an_offset_carry_torque_and_com_pushes_keep_their_stream():
    com = PushSchedule((100.0, 100.0), 0.5, 0.25)
    off = PushSchedule((100.0, 100.0), 0.5, 0.25, offset=0.3)
    r1, r2 = np.random.default_rng(0), np.random.default_rng(0)
    w_com = com.update(0.5, r1, np.eye(3)).copy()
    w_off = off.update(0.5, r2, np.eye(3)).copy()
    np.testing.assert_allclose(w_com[:3], w_off[:3])  # same force direction and size
    assert np.all(w_com[3:] == 0.0)
    assert 0.0 < np.linalg.norm(w_off[3:]) <= 0.3 * 100.0 + 1e-9
    assert abs(w_off[3:] @ w_off[:3]) < 1e-9  # τ = r × f is orthogonal to f
    assert np.all(off.update(0.75, r2, np.eye(3)) == 0.0)  # the push ended
    with pytest.raises(ValueError, match="push_offset"):
        PushSchedule((0.0, 1.0), 1.0, 0.5, offset=-0.1)


def test_torque_pushes_tilt_the_body_more_than_com_pushes():
    tilts = {}
    for offset in (0.0, 0.3):
        env = _env(
            push_force=(200.0, 200.0),
            push_interval=0.5,
            push_duration=0.2,
            push_offset=offset,
            command=(1.0, 0.0, 0.0),
        )
        env.reset(seed=0)
        worst = 0.0
        for _ in range(80):
            _, _, term, _, info = env.step(np.zeros(12))
            worst = max(worst, info["errors"]["orientation"])
            if term:
                break
        tilts[offset] = worst
        assert ("push_torque" in info) and info["push_torque"].shape == (3,)
    assert tilts[0.3] > 2 * tilts[0.0]


def test_swing_targets_are_the_planned_footholds():
    """The planner's footholds (lever arms) and the env's swing targets are one computation."""
    for hip in ("commanded", "measured"):
        env = _env(command=(1.2, 0.0, 0.8), yaw_rate_range=(-0.8, 0.8), foothold_hip=hip)
        env.reset(seed=4)
        u = env.unwrapped
        checked = 0
        for _ in range(30):
            env.step(np.zeros(12))
            prob = u.plan_problem()
            u.loop.plan_swing()
            for i in np.nonzero(~u.loop.contact)[0]:
                k_td = int(round((u.swing.t_land[i] - u.loop.t) / 0.025))
                if 0 < k_td < prob.contact.shape[0] and prob.contact[k_td, i]:
                    np.testing.assert_allclose(
                        prob.footholds[k_td, i], u.swing.target[i], atol=1e-9
                    )
                    checked += 1
        assert checked > 10


def test_path_displacement_is_the_exact_arc():
    cmd = Command(1.0, 0.0, 1.5, 0.3)
    t = np.linspace(0.0, 2 * np.pi / 1.5, 7)
    d = path_displacement(GROUND, 0.0, cmd, t)
    radius = 1.0 / 1.5
    centre = np.array([0.0, radius, 0.0])
    np.testing.assert_allclose(np.linalg.norm(d - centre, axis=1), radius, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d[-1], 0.0, rtol=0, atol=1e-12)  # one full turn comes back
    straight = path_displacement(GROUND, 0.3, Command(1.0, 0.5, 0.0, 0.3), 2.0)
    np.testing.assert_allclose(
        straight,
        2.0 * np.array([np.cos(0.3) - 0.5 * np.sin(0.3), np.sin(0.3) + 0.5 * np.cos(0.3), 0]),
    )


def test_a_standing_gait_takes_a_zero_command_option_and_refuses_any_other():
    env = gym.make("so3loco/QuadrupedSRB-v0", gait="stand")
    env.reset(seed=0, options={"command": (0.0, 0.0, 0.0)})
    for command in ((0.5, 0.1, 0.2), (0.0, 0.0, 0.3)):
        with pytest.raises(ValueError, match="never lifts"):
            env.reset(seed=0, options={"command": command})
