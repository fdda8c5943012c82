"""Swing trajectories: the velocities are the positions' derivatives; the ends are the feet."""

import numpy as np
from scipy.spatial.transform import Rotation

from so3loco.controller.planner.swing import SwingPlan


def test_swing_velocity_is_the_derivative_of_the_position_and_the_ends_are_met():
    rng = np.random.default_rng(0)
    n = 3
    normal = np.array([0.0, 0.0, 1.0])
    plan = SwingPlan(
        start=rng.normal(size=(n, 3)),
        target=rng.normal(size=(n, 3)),
        t_lift=np.array([0.0, 0.05, 0.1]),
        t_land=np.array([0.2, 0.3, 0.25]),
        normal=normal,
        apex=0.08,
    )
    times = np.linspace(0.01, 0.24, 47)
    h = 1e-6
    p, v = plan.reference_many(times)
    p_plus, _ = plan.reference_many(times + h)
    p_minus, _ = plan.reference_many(times - h)
    inside = (times[:, None] > plan.t_lift + h) & (times[:, None] < plan.t_land - h)
    fd = (p_plus - p_minus) / (2 * h)
    np.testing.assert_allclose(v[inside], fd[inside], rtol=1e-6, atol=1e-6)
    start, _ = plan.reference_many(plan.t_lift)
    end, _ = plan.reference_many(plan.t_land)
    idx = np.arange(n)
    np.testing.assert_allclose(start[idx, idx], plan.start, rtol=0, atol=1e-12)
    np.testing.assert_allclose(end[idx, idx], plan.target, rtol=0, atol=1e-12)
    # the apex: half-way through, the foot is `apex` above the straight line, along the normal
    mid = 0.5 * (plan.t_lift + plan.t_land)
    p_mid, _ = plan.reference_many(mid)
    line = 0.5 * (plan.start + plan.target)
    np.testing.assert_allclose((p_mid[idx, idx] - line) @ normal, plan.apex, rtol=1e-12)


def test_before_lift_off_the_foot_waits_at_its_start_and_after_touch_down_at_its_target():
    plan = SwingPlan(
        start=np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]),
        target=np.array([[0.2, 0.1, 0.0], [1.3, -0.1, 0.05]]),
        t_lift=np.array([0.1, 0.2]),
        t_land=np.array([0.3, 0.35]),
        normal=np.array([0.0, 0.0, 1.0]),
        apex=0.08,
    )
    p, v = plan.reference_many(np.array([0.0, 0.05, 0.4, 1.0]))
    np.testing.assert_allclose(p[:2], np.broadcast_to(plan.start, (2, 2, 3)), rtol=0, atol=1e-15)
    np.testing.assert_allclose(p[2:], np.broadcast_to(plan.target, (2, 2, 3)), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(v, 0.0)


def _flight(rng, n=4):
    from so3loco.controller.planner.swing import FlightSwing

    plan = SwingPlan(
        start=rng.normal(size=(n, 3)),
        target=rng.normal(size=(n, 3)),
        t_lift=np.full(n, 0.5),
        t_land=np.full(n, 0.95),
        normal=np.array([0.0, 0.0, 1.0]),
        apex=0.1,
    )
    R0 = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    return FlightSwing(
        plan,
        R0,
        np.array([0.3, -11.0, 0.5]),
        rng.normal(size=3),
        rng.normal(size=3),
        0.5,
        lifted=rng.normal(size=(n, 3)),
        tucked=rng.normal(size=(n, 3)),
        t_tuck=0.08,
        t_reach=0.12,
    )


def test_a_flight_swing_velocity_is_the_derivative_of_its_position():
    fs = _flight(np.random.default_rng(1))
    times = np.linspace(0.51, 0.94, 60)
    h = 1e-6
    _, v = fs.reference_many(times)
    fd = (fs.reference_many(times + h)[0] - fs.reference_many(times - h)[0]) / (2 * h)
    np.testing.assert_allclose(v, fd, rtol=1e-6, atol=1e-5)


def test_a_flight_swing_carries_the_feet_with_the_ballistic_body_tucked_then_onto_the_footholds():
    """Against scipy's rotations and the ballistic closed form: the feet start where they
    lifted off, hold their tucked place in the turning body, and end on the footholds."""
    fs = _flight(np.random.default_rng(2))

    def body(t):
        tau = t - fs.t0
        R = fs.R0 @ Rotation.from_rotvec(tau * fs.w0).as_matrix()
        return R, fs.p0 + fs.v0 * tau + 0.5 * np.array([0.0, 0.0, -9.81]) * tau**2

    for t, offset in ((0.5, fs.lifted), (0.6, fs.tucked), (0.8, fs.tucked)):
        R, p = body(t)
        feet, _ = fs.reference(t)
        np.testing.assert_allclose((feet - p) @ R, offset, rtol=0, atol=1e-12)
    feet, _ = fs.reference(0.95)
    np.testing.assert_allclose(feet, fs.plan.target, rtol=0, atol=1e-12)


def test_a_leg_that_lifts_alone_starts_its_swing_where_its_foot_is():
    """The monopod's one leg, and a wave gait's legs one at a time: each lift-off starts that
    leg's swing at the period's time, from where its foot was at the end of its stance."""
    import gymnasium as gym

    import so3loco.envs  # noqa: F401

    for env_id, gait in (("so3loco/MonopodSRB-v0", "hop"), ("so3loco/TripodSRB-v0", "wave")):
        env = gym.make(env_id, gait=gait, action_mode="residual")
        env.reset(seed=0)
        loop = env.unwrapped.loop
        lifts = 0
        for _ in range(40):
            before = loop.contact.copy()
            env.step(np.zeros(env.action_space.shape))
            for leg in np.nonzero(before & ~loop.contact)[0]:
                swing = loop.followed_swing()
                assert swing.t_lift[leg] == loop.t, (env_id, leg)
                np.testing.assert_allclose(swing.start[leg], loop.feet[leg], atol=1e-12)
                lifts += 1
        env.close()
        assert lifts >= 3, env_id
