"""The joint-level action modes of the articulated ids: PD targets and joint residuals."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import so3loco.envs  # noqa: F401
from so3loco.envs.actions import ACTION_MODES


@pytest.mark.parametrize("mode", ["joint_pd", "joint_residual"])
def test_joint_modes_pass_check_env_and_label_in_force_space(mode):
    env = gym.make("so3loco/Quadruped-v0", action_mode=mode, expert_labels=True)
    check_env(env.unwrapped, skip_render_check=True)
    _, info = env.reset(seed=0)
    assert info["expert_action"].shape == (12,)


def test_joint_modes_need_joints_and_valid_gains():
    with pytest.raises(ValueError, match="articulated"):
        gym.make("so3loco/QuadrupedSRB-v0", action_mode="joint_pd")
    with pytest.raises(ValueError, match="joint_kp"):
        gym.make("so3loco/Quadruped-v0", action_mode="joint_pd", joint_kp=-1.0)
    with pytest.raises(ValueError, match="valid"):
        gym.make("so3loco/Quadruped-v0", action_mode="joints")
    assert set(ACTION_MODES) == {"grf", "residual", "joint_pd", "joint_residual"}


def test_joint_pd_holds_the_standing_pose_and_follows_its_targets():
    env = gym.make("so3loco/Quadruped-v0", action_mode="joint_pd", command=(0.0, 0.0, 0.0))
    env.reset(seed=0)
    u = env.unwrapped
    fid = u.fidelity
    for _ in range(40):  # 1 s of zero action: the standing pose, held by the PD
        _, _, term, _, info = env.step(np.zeros(12))
        assert not term
        np.testing.assert_array_equal(info["forces"], 0.0)
    q, _ = fid.joint_state()
    assert np.max(np.abs(q - fid.nominal_joints)) < 0.3
    assert u.state.p[2] > 0.6 * fid.nominal_height
    # a bent-knee target bends the knees: the trunk comes down
    bend = np.tile([0.0, 0.4, -0.8], 4)
    for _ in range(20):
        env.step(bend)
    q2, _ = fid.joint_state()
    knees = slice(2, 12, 3)
    assert np.all(q2[knees] < q[knees] - 0.1)
    assert u.state.p[2] < fid.nominal_height - 0.03


def test_joint_residual_is_the_residual_mode_at_zero_and_moves_the_joints_otherwise():
    kwargs = dict(command=(0.8, 0.0, 0.0))
    a = gym.make("so3loco/Quadruped-v0", action_mode="residual", **kwargs)
    b = gym.make("so3loco/Quadruped-v0", action_mode="joint_residual", **kwargs)
    oa, _ = a.reset(seed=3)
    ob, _ = b.reset(seed=3)
    for _ in range(30):
        oa, ra, *_ = a.step(np.zeros(12))
        ob, rb, *_ = b.step(np.zeros(12))
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb
    c = gym.make("so3loco/Quadruped-v0", action_mode="joint_residual", **kwargs)
    c.reset(seed=3)
    for _ in range(30):
        oc, *_ = c.step(np.tile([0.0, 0.0, 0.5], 4))  # knee torques on top
    assert not np.allclose(oc, ob)


def test_the_joint_pd_torque_is_kp_times_the_angle_error_minus_kd_times_the_rate():
    """One physics step of ``simulate_pd``: the torques it commands are
    ``K_p (q* − q) − K_d q̇`` of the state it started from (with K_p ≠ K_d, a swap shows)."""
    env = gym.make("so3loco/Quadruped-v0", action_mode="joint_pd")
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.full(12, 0.3, np.float32))  # the legs moving: q̇ ≠ 0
    fid = env.unwrapped.fidelity
    q, qd = (np.array(a) for a in fid.joint_state())
    targets = fid.nominal_joints + 0.2
    kp, kd = 55.0, 3.0
    fid.simulate_pd(targets, kp, kd, np.ones(4, bool), np.zeros(6), 1)
    np.testing.assert_allclose(
        fid.data.ctrl[:12], kp * (targets - q) - kd * qd, rtol=1e-12, atol=1e-12
    )
