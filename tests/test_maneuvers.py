"""Maneuvers as data, and the back-flip in closed loop."""

import gymnasium as gym
import numpy as np
import pytest

import so3loco.envs  # noqa: F401
from so3loco.controller import GROUND, Maneuver, backflip, so3
from so3loco.train.bench_controllers import _record_turn, flipped_and_stood
from so3loco.train.rollout import EpisodeLog


def test_backflip_schedule_and_reference_are_consistent():
    m = backflip()
    names = [p.name for p in m.phases]
    assert names == ["stand", "crouch", "push", "flight", "land"]
    starts = np.cumsum([0.0] + [p.duration for p in m.phases])
    t_flight = 0.5 * (starts[3] + starts[4])
    # sampled from 0 to the end of the rise (0.4 s) and a 0.1 s hold, both ends included
    assert m.times[0] == 0.0 and m.times[-1] == pytest.approx(starts[-1] + 0.4 + 0.1, abs=1e-9)
    assert not m.contact([t_flight])[0].any()
    assert m.contact([starts[-1] + 1.0])[0].all()  # every foot down after the end
    np.testing.assert_allclose(
        m.time_to_touchdown(t_flight), starts[4] - t_flight, rtol=0, atol=1e-9
    )
    assert m.turned() == pytest.approx(-2 * np.pi, abs=1e-9)
    # θ̇ is the derivative of θ; in flight the vertical motion is ballistic
    dt = np.diff(m.times)
    np.testing.assert_allclose(
        np.diff(m.theta) / dt, 0.5 * (m.theta_dot[1:] + m.theta_dot[:-1]), atol=0.05
    )
    # the displacement is the velocity's integral in every phase, and the flip ends where
    # it started, at rest
    np.testing.assert_allclose(
        np.diff(m.dp, axis=0) / dt[:, None], 0.5 * (m.dv[1:] + m.dv[:-1]), rtol=0, atol=0.02
    )
    np.testing.assert_allclose(m.dv[-1], 0.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(m.dp[-1, 2], 0.0, rtol=0, atol=1e-3)
    fl = (m.times > starts[3] + 0.01) & (m.times < starts[4] - 0.01)
    np.testing.assert_allclose(np.gradient(m.dv[:, 2], m.times)[fl], -9.81, rtol=0, atol=1e-6)
    R, w, p, v = m.reference(GROUND.frame, np.zeros(3), [starts[3] + 0.1])
    np.testing.assert_allclose(so3.log(R[0])[1], np.interp(starts[3] + 0.1, m.times, m.theta))
    assert isinstance(m, Maneuver) and m.n_legs == 4


def test_bad_maneuvers_raise():
    with pytest.raises(ValueError, match="crouch_height"):
        backflip(crouch_height=0.4)
    for name in ("height", "crouch_height", "t_push", "t_flight", "t_land", "t_crouch", "t_rise"):
        with pytest.raises(ValueError, match=rf"^backflip {name} must be a positive"):
            backflip(**{name: -1.0})
    with pytest.raises(ValueError, match="valid maneuvers"):
        gym.make("so3loco/QuadrupedSRB-v0", maneuver="frontflip")
    with pytest.raises(ValueError, match="no gait or command"):
        gym.make("so3loco/QuadrupedSRB-v0", maneuver="backflip", gait="trot")
    with pytest.raises(ValueError, match="legs"):
        gym.make("so3loco/TripodSRB-v0", maneuver=backflip(n_legs=4))


def _flip(controller, config=None, seed=0):
    env = gym.make(
        "so3loco/QuadrupedBackflipSRB-v0",
        action_mode="residual",
        controller=controller,
        controller_config=config,
    )
    env.reset(seed=seed)
    log = EpisodeLog(seed=seed)
    for _ in range(env.spec.max_episode_steps):
        _, _, term, trunc, info = env.step(np.zeros(12))
        log.reach_violations += info.get("reach_violations", 0)
        _record_turn(log, env, info)
        if term:
            log.fell = True
            break
    return log


def test_the_nmpc_flips_and_stands_within_reach():
    log = _flip("nmpc")
    assert flipped_and_stood(log), log.extra
    assert log.reach_violations == 0


def test_world_frame_euler_mpc_cannot_flip_and_the_pitch_first_chart_can():
    from so3loco.controller import default_settings

    world = _flip("convex_mpc")
    assert not flipped_and_stood(world)
    chart = _flip("convex_mpc", default_settings("convex_mpc", chart="yxz"))
    assert flipped_and_stood(chart)


def test_retime_lands_on_a_detected_touchdown_and_waits_for_a_late_one():
    m = backflip()
    starts = np.cumsum([0.0] + [p.duration for p in m.phases])
    mid_flight, land = 0.5 * (starts[3] + starts[4]), starts[4]
    low, high = m.touchdown_height - 0.01, m.touchdown_height + 0.05
    # early contact: the schedule jumps to the landing phase
    assert m.retime(mid_flight, low, True, 0.0, 0.1) == pytest.approx(land)
    # rising, or still above: no jump
    assert m.retime(mid_flight, low, False, 0.0, 0.1) == mid_flight
    assert m.retime(mid_flight, high, True, 0.0, 0.1) == mid_flight
    # the planned touch-down passes with the body still up: hold, but not for ever
    assert m.retime(land + 0.01, high, True, 0.0, 0.1) < land
    assert m.retime(land + 0.01, high, True, 0.1, 0.1) == land + 0.01
    assert m.retime(land + 0.01, low, True, 0.0, 0.1) == land + 0.01


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(maneuver="floor_to_wall"), "needs a terrain with one"),
        (dict(maneuver="backflip", robot="monopod"), "at least 4 feet"),
        (dict(maneuver="backflip", surface="wall"), "adhesion"),
    ],
)
def test_a_maneuver_where_it_cannot_be_done_is_refused(kwargs, match):
    from so3loco.envs import LeggedEnv

    with pytest.raises(ValueError, match=match):
        LeggedEnv(**kwargs)
