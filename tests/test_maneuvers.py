"""Maneuvers as data, and the back-flip in closed loop."""

import gymnasium as gym
import numpy as np
import pytest

import so3loco.envs  # noqa: F401
from so3loco.controller import GROUND, BodyState, Maneuver, backflip, flips, side_back_flip, so3
from so3loco.train.bench_controllers import _record_turn, flipped_and_stood, turned_fraction
from so3loco.train.rollout import EpisodeLog


def _rate_is_the_rotation_s_derivative(m, atol):
    """ω is the derivative of Q on the manifold: Log(Q_kᵀ Q_k+1) / Δt, in the body frame."""
    dt = np.diff(m.times)
    steps = so3.log(np.einsum("kji,kjl->kil", m.rotation[:-1], m.rotation[1:])) / dt[:, None]
    body = np.einsum("kji,kj->ki", m.rotation[:-1], 0.5 * (m.rate[1:] + m.rate[:-1]))
    np.testing.assert_allclose(steps, body, rtol=0, atol=atol)


def test_backflip_schedule_and_reference_are_consistent():
    m = backflip()
    names = [p.name for p in m.phases]
    assert names == ["stand", "crouch", "push", "flight", "land"]
    starts = np.cumsum([0.0] + [p.duration for p in m.phases])
    t_flight = 0.5 * (starts[3] + starts[4])
    # sampled from 0 to the end of the rise (0.4 s) and a 0.1 s hold, both ends included
    assert m.times[0] == 0.0 and m.times[-1] == pytest.approx(starts[-1] + 0.4 + 0.1, abs=1e-9)
    assert m.episode_time == 2.5
    assert not m.contact([t_flight])[0].any()
    assert m.contact([starts[-1] + 1.0])[0].all()  # every foot down after the end
    np.testing.assert_allclose(
        m.time_to_touchdown(t_flight), starts[4] - t_flight, rtol=0, atol=1e-9
    )
    # one full turn about −y (nose up), ending where it began
    assert m.arc() == pytest.approx(2 * np.pi, abs=1e-9)
    np.testing.assert_allclose(m.rotation[-1], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(m.rate[:, [0, 2]], 0.0, atol=0)
    assert np.all(m.rate[:, 1] <= 0.0)
    _rate_is_the_rotation_s_derivative(m, atol=0.05)
    # the displacement is the velocity's integral in every phase, and the flip ends where
    # it started, at rest
    dt = np.diff(m.times)
    np.testing.assert_allclose(
        np.diff(m.dp, axis=0) / dt[:, None], 0.5 * (m.dv[1:] + m.dv[:-1]), rtol=0, atol=0.02
    )
    np.testing.assert_allclose(m.dv[-1], 0.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(m.dp[-1, 2], 0.0, rtol=0, atol=1e-3)
    fl = (m.times > starts[3] + 0.01) & (m.times < starts[4] - 0.01)
    np.testing.assert_allclose(np.gradient(m.dv[:, 2], m.times)[fl], -9.81, rtol=0, atol=1e-6)
    # between samples the reference is the geodesic: in flight the angle grows linearly
    t = starts[3] + 0.1 + 0.0004  # between two samples
    R, w, p, v = m.reference(GROUND.frame, np.zeros(3), [t - 0.0004, t, t + 0.0006])
    angle = -so3.log(R)[:, 1]
    assert angle[1] - angle[0] == pytest.approx(0.4 * (angle[2] - angle[0]), rel=1e-9)
    assert isinstance(m, Maneuver) and m.n_legs == 4


def test_side_back_flip_is_a_side_flip_then_a_back_flip_each_from_a_stand():
    m = side_back_flip()
    names = [p.name for p in m.phases]
    assert names == ["stand", "crouch", "push", "flight", "land", "rise"] + names[:5]
    assert m.arc() == pytest.approx(4 * np.pi, abs=1e-9)
    np.testing.assert_allclose(m.rotation[-1], np.eye(3), atol=1e-12)
    _rate_is_the_rotation_s_derivative(m, atol=0.05)
    bounds = np.cumsum([p.duration for p in m.phases])
    first = m.times < bounds[5]  # the side flip, to its landing's end
    np.testing.assert_allclose(m.rate[first][:, 1:], 0.0, atol=0)  # about x only
    np.testing.assert_allclose(m.rate[~first][:, [0, 2]], 0.0, atol=0)  # then about y only
    assert m.rate[first, 0].max() > 10.0 and m.rate[~first, 1].min() < -10.0
    # between the flips it stands at the nominal height, upright, every foot down
    mid = 0.5 * (bounds[5] + bounds[6])
    R, _, p, _ = m.reference(GROUND.frame, np.zeros(3), [bounds[6] - 1e-3])
    np.testing.assert_allclose(R[0], np.eye(3), atol=1e-12)
    assert p[0, 2] == pytest.approx(0.0, abs=1e-9) and m.contact([mid])[0].all()
    with pytest.raises(ValueError, match="unit vectors"):
        flips(((2.0, 0.0, 0.0),), "bad")


def test_a_turn_is_counted_from_the_rotation_accumulated_along_the_reference():
    """A body that follows the reference turns it all; one that never turns (its R, like the
    reference's, ends where it began) counts 0; one turning the wrong way counts negative."""
    m = backflip()
    times = np.arange(0.0, 1.6, 0.025)
    R, w, _, _ = m.reference(GROUND.frame, np.zeros(3), times)
    rate = np.einsum("kji,kj->ki", R, w)
    speed = np.linalg.norm(rate, axis=1, keepdims=True)
    axes = np.divide(rate, speed, out=np.zeros_like(rate), where=speed > 1e-9)
    assert turned_fraction(R, axes, m.arc()) == pytest.approx(1.0, abs=0.01)
    still = np.broadcast_to(np.eye(3), R.shape)
    assert turned_fraction(still, axes, m.arc()) == 0.0
    assert turned_fraction(np.swapaxes(R, 1, 2), axes, m.arc()) == pytest.approx(-1.0, abs=0.01)
    log = EpisodeLog(seed=0)
    log.extra.update(R=list(still), axes=list(axes), arc=m.arc(), final_error=0.0)
    assert not flipped_and_stood(log)


def test_a_turn_the_body_finishes_after_the_reference_stopped_turning_counts():
    """A body 0.1 s behind the back-flip's reference does the whole turn, its last part after
    the reference stands still: the recorder keeps the turn's axis there, so it counts 1."""
    from types import SimpleNamespace

    m = backflip()
    times = np.arange(0.0, 2.5, 0.025)
    R, w, _, _ = m.reference(GROUND.frame, np.zeros(3), times)
    late, _, _, _ = m.reference(GROUND.frame, np.zeros(3), times - 0.1)
    log = EpisodeLog(seed=0)
    for k in range(len(times)):
        ref = SimpleNamespace(R=R[k : k + 1], w=w[k : k + 1])
        run = SimpleNamespace(reference=lambda _, ref=ref: ref, maneuver=m)
        env = SimpleNamespace(
            unwrapped=SimpleNamespace(
                loop=SimpleNamespace(run=run),
                state=SimpleNamespace(R=late[k]),
                fidelity=None,
            )
        )
        _record_turn(log, env, {"errors": {"orientation": 0.0}})
    assert turned_fraction(np.array(log.extra["R"]), np.array(log.extra["axes"]), m.arc()) == (
        pytest.approx(1.0, abs=0.01)
    )


def test_bad_maneuvers_raise():
    from so3loco.envs import LeggedEnv

    with pytest.raises(ValueError, match="crouch_height"):
        backflip(crouch_height=0.4)
    for name in ("height", "crouch_height", "t_push", "t_flight", "t_land", "t_crouch", "t_rise"):
        with pytest.raises(ValueError, match=rf"^backflip {name} must be a positive"):
            backflip(**{name: -1.0})
    with pytest.raises(ValueError, match="valid maneuvers"):
        gym.make("so3loco/QuadrupedSRB-v0", maneuver="frontflip")
    with pytest.raises(ValueError, match="no gait or command"):
        gym.make("so3loco/QuadrupedBackflipSRB-v0", gait="trot")
    with pytest.raises(ValueError, match="would build another env under its name"):
        gym.make("so3loco/QuadrupedSRB-v0", maneuver="backflip")  # a gait's id: not a flip
    with pytest.raises(ValueError, match="legs"):
        LeggedEnv(robot="tripod", maneuver=backflip(n_legs=4))


def _flip(controller, config=None, seed=0, env_id="so3loco/QuadrupedBackflipSRB-v0", on_step=None):
    env = gym.make(env_id, action_mode="residual", controller=controller, controller_config=config)
    env.reset(seed=seed)
    log = EpisodeLog(seed=seed)
    for _ in range(env.spec.max_episode_steps):
        _, _, term, trunc, info = env.step(np.zeros(12))
        log.reach_violations += info.get("reach_violations", 0)
        _record_turn(log, env, info)
        if on_step is not None:
            on_step(env.unwrapped)
        if term:
            log.fell = True
            break
    return log


@pytest.mark.slow
def test_the_articulated_backflip_flips_and_stands_within_the_motor_limits():
    """QuadrupedBackflip-v0: the whole turn and the stand, no motor asked past its limit in any
    physics step, and in the flight the robot keeps its angular momentum (its feet off the
    ground: with the feet on a world-frame path the rear ones stayed down and braked the turn
    to half)."""
    import mujoco

    momentum = []

    def in_flight(u):
        if u.loop.run.maneuver.airborne(u.loop.clock):
            m, d = u.fidelity.model, u.fidelity.data
            mujoco.mj_subtreeVel(m, d)
            momentum.append(d.subtree_angmom[u.fidelity.parts.trunk][1])

    log = _flip("nmpc", env_id="so3loco/QuadrupedBackflip-v0", on_step=in_flight)
    assert flipped_and_stood(log), log.extra.get("final_error")
    assert log.extra["saturated_steps"] == 0
    assert len(momentum) > 10 and abs(momentum[-1] - momentum[0]) < 0.03 * abs(momentum[0])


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


def test_after_a_flight_the_reference_stands_over_where_the_body_came_down():
    """At the touch-down that ends a flight the reference moves along the ground to the COM
    (its height kept): the feet land under the hips of the body where it is, and a stance
    about the point the flight was meant to reach would tip over the landed feet."""
    from so3loco.envs.loop.maneuver_run import ManeuverRun

    m = backflip()
    run = ManeuverRun(m, GROUND, 0.025, 0.1)
    run.reset(np.array([0.0, 0.0, 0.3]))
    starts = np.cumsum([0.0] + [p.duration for p in m.phases])
    run.clock = starts[4] - 0.03  # the flight's end is within the coming period
    before = run.point().copy()
    landed = np.array([before[0] + 0.12, before[1] - 0.07, m.touchdown_height - 0.02])
    state = BodyState(np.eye(3), np.zeros(3), landed, np.array([0.0, 0.0, -2.0]))
    run.advance(state)
    assert run.clock == pytest.approx(starts[4])  # the touch-down, detected
    after = run.point()
    np.testing.assert_allclose(after[:2], landed[:2], atol=1e-12)
    # the height is the reference's own at the new clock (the start's, moved sideways)
    assert after[2] == pytest.approx(m.reference(GROUND.frame, [0, 0, 0.3], [run.clock])[2][0, 2])
    run.advance(state)  # in stance it stays where it is
    np.testing.assert_allclose(run.point()[:2], landed[:2], atol=1e-12)


@pytest.mark.slow
def test_the_nmpc_does_the_side_then_back_flip_and_no_chart_does():
    from so3loco.controller import default_settings

    def episode(controller, config=None):
        env = gym.make(
            "so3loco/QuadrupedSideBackFlipSRB-v0", controller=controller, controller_config=config
        )
        env.reset(seed=0)
        log = EpisodeLog(seed=0)
        for _ in range(env.spec.max_episode_steps):
            _, _, term, _, info = env.step(np.zeros(12))
            _record_turn(log, env, info)
            if term:
                log.fell = True
                break
        return log

    assert flipped_and_stood(episode("nmpc"))
    for chart in ("zyx", "yxz", "xyz"):
        log = episode("convex_mpc", default_settings("convex_mpc", chart=chart))
        assert log.fell and not flipped_and_stood(log), chart


def test_every_controllers_task_builds_its_env_for_every_variant_it_runs():
    """``bench controllers`` makes each task's env with each of its variants' settings: a
    task whose command its robot's range refuses (the turn's 1.5 rad/s) would stop the
    whole table at its row."""
    from so3loco.controller import default_settings
    from so3loco.train.bench_controllers import TASKS, VARIANTS, _variants_for
    from so3loco.train.rollout import make_env

    for task in TASKS.values():
        for v in _variants_for(task, tuple(VARIANTS)):
            controller, overrides = VARIANTS[v]
            plain = make_env(task.env_id, env_kwargs=dict(task.env_kwargs)).unwrapped
            config = default_settings(controller, plain.surface, plain.gait, **overrides)
            env = make_env(
                task.env_id,
                "residual",
                seconds=task.seconds,
                env_kwargs=dict(task.env_kwargs),
                controller=controller,
                controller_config=config,
            )
            env.reset(seed=0, options=task.reset_options)
            env.close()


def test_a_flip_knows_its_flight_and_the_push_before_it():
    from so3loco.controller import floor_to_wall, tall_backflip

    for m in (backflip(), tall_backflip(), side_back_flip()):
        starts = np.concatenate([[0.0], np.cumsum([p.duration for p in m.phases])])
        for phase, t0, t1 in zip(m.phases, starts[:-1], starts[1:], strict=True):
            mid = 0.5 * (t0 + t1)
            assert m.airborne(mid) == (phase.name == "flight"), (m.name, phase.name)
            assert m.before_flight(mid) == (phase.name == "push"), (m.name, phase.name)
        assert m.flies and not m.airborne(m.duration + 1.0)
    wall = floor_to_wall()
    assert not wall.flies
    assert not any(wall.airborne(t) or wall.before_flight(t) for t in np.arange(0, 10, 0.05))
    assert tall_backflip().touchdown_height > backflip().touchdown_height  # the higher crouch
