"""The planner against its own formulas: footholds (13), lever arms, the reference (over a
plane and over relief), gait phases."""

import math

import gymnasium as gym
import numpy as np
import pytest

import so3loco.envs  # noqa: F401
from so3loco.controller import GAITS, GROUND, ROBOTS, WALL, BodyState, Command, get_gait, so3
from so3loco.controller.planner.reference import (
    GROUND_WINDOW,
    PlanSpec,
    ReferenceAnchor,
    desired_rotation,
    follow_ground,
    foothold,
    path_displacement,
    plan,
    reference_trajectory,
    touchdown_footholds,
)
from so3loco.controller.terrain import HeightField

G = 9.81


def _surface(name):
    return {"ground": GROUND, "wall": WALL}[name]


@pytest.mark.parametrize("surface_name", ["ground", "wall"])
def test_foothold_rule_13_sign_and_size(surface_name):
    robot = ROBOTS["quadruped"]
    surf = _surface(surface_name)
    S = surf.frame
    h, t_st = 0.3, 0.3
    hip = surf.project(np.array(surf.origin) + 0.1 * S[:, 0] + 0.05 * S[:, 1])
    v_d = S @ np.array([1.0, 0.2, 0.0])
    # at the desired velocity: half a stance ahead, along v_d
    p = foothold(robot, surf, hip, v_d, v_d, t_st, h)
    np.testing.assert_allclose(p - hip, 0.5 * t_st * v_d, rtol=0, atol=1e-12)
    # faster than desired: the foot goes further, by sqrt(h/g) per m/s (the capture-point term)
    dv = S @ np.array([0.3, -0.1, 0.0])
    p2 = foothold(robot, surf, hip, v_d + dv, v_d, t_st, h)
    np.testing.assert_allclose(p2 - p, math.sqrt(h / G) * dv, rtol=0, atol=1e-12)
    # a normal velocity error moves nothing: the foothold stays on the surface
    p3 = foothold(robot, surf, hip, v_d + 0.5 * surf.normal, v_d, t_st, h)
    np.testing.assert_allclose(p3, p, rtol=0, atol=1e-12)
    # the centripetal term: (h/g) ψ̇ v × n, outward of the turn
    yaw_rate = 1.5
    p4 = foothold(robot, surf, hip, v_d, v_d, t_st, h, yaw_rate=yaw_rate)
    np.testing.assert_allclose(
        p4 - p, (h / G) * yaw_rate * np.cross(v_d, surf.normal), rtol=0, atol=1e-12
    )
    # the step is capped at 0.6 leg lengths, along the same direction
    far = foothold(robot, surf, hip, v_d + 20 * dv, v_d, t_st, h)
    step = far - hip
    assert np.linalg.norm(step) == pytest.approx(0.6 * robot.leg_length, rel=1e-12)
    raw = 0.5 * t_st * v_d + math.sqrt(h / G) * 20 * dv
    np.testing.assert_allclose(
        step / np.linalg.norm(step), raw / np.linalg.norm(raw), rtol=0, atol=1e-12
    )


def _state(surface, p_offset=(0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0), yaw=0.0):
    S = surface.frame
    R = desired_rotation(surface, yaw)
    p = np.array(surface.origin) + 0.3 * surface.normal + S @ np.asarray(p_offset)
    return BodyState(R=R, w=np.zeros(3), p=p, v=S @ np.asarray(v))


@pytest.mark.parametrize("surface_name", ["ground", "wall"])
def test_reference_trajectory_follows_its_formulas(surface_name):
    surf = _surface(surface_name)
    S = surf.frame
    anchor = ReferenceAnchor(np.array(surf.origin) + 0.3 * surf.normal, 0.4)
    cmd = Command(0.8, 0.1, 0.7, 0.3)
    N, dt = 10, 0.025
    ref = reference_trajectory(surf, anchor, cmd, N, dt)
    for k in range(N + 1):
        psi = 0.4 + 0.7 * k * dt
        Rz = so3.exp(np.array([0.0, 0.0, psi]))
        np.testing.assert_allclose(ref.R[k], S @ Rz, rtol=0, atol=1e-12)
        # the exact arc: p_d(t) − p_d(0) = ∫ v_d, checked against a fine quadrature
        t = k * dt
        s = np.linspace(0.0, t, 2001)
        v = np.array([S @ so3.exp(np.array([0, 0, 0.4 + 0.7 * si])) @ [0.8, 0.1, 0] for si in s])
        integral = np.trapezoid(v, s, axis=0) if t > 0 else np.zeros(3)
        np.testing.assert_allclose(ref.p[k] - anchor.p, integral, rtol=0, atol=1e-7)
        np.testing.assert_allclose(ref.v[k], S @ Rz @ [0.8, 0.1, 0.0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(ref.w[k], S @ [0.0, 0.0, 0.7], rtol=0, atol=1e-12)


@pytest.mark.parametrize("surface_name", ["ground", "wall"])
def test_plan_lever_arms_are_footholds_minus_the_planned_com(surface_name):
    robot = ROBOTS["quadruped"]
    surf = _surface(surface_name)
    gait = get_gait("quadruped", "trot", wall=surface_name == "wall")
    state = _state(surf, p_offset=(0.02, -0.01, 0.0), v=(0.9, 0.05, 0.0), yaw=0.1)
    anchor = ReferenceAnchor(state.p - surf.frame @ [0.03, 0.0, 0.0], 0.1)
    cmd = Command(1.0, 0.0, 0.3, 0.3)
    feet = surf.project(state.p + robot.hip_array @ state.R.T)
    N, dt, t0 = 10, 0.025, 0.05
    prob = plan(PlanSpec(robot, gait, surf, N, dt), t0, state, feet, anchor, cmd)
    ref = reference_trajectory(surf, anchor, cmd, N, dt)
    p_hat = state.p + (ref.p - ref.p[0])
    contact = gait.contact(t0 + dt * np.arange(N))
    np.testing.assert_array_equal(prob.contact, contact)
    for k in range(N):
        for i in range(robot.n_legs):
            if not contact[k, i]:
                np.testing.assert_array_equal(prob.lever[k, i], 0.0)
                continue
            np.testing.assert_allclose(
                prob.lever[k, i], prob.footholds[k, i] - p_hat[k], rtol=0, atol=1e-12
            )
            if contact[: k + 1, i].all():  # in stance from k = 0: the current foot
                np.testing.assert_allclose(prob.footholds[k, i], feet[i], rtol=0, atol=1e-12)
    # a leg that touches down at step k lands where touchdown_footholds puts it, k dt ahead
    starts = contact.copy()
    starts[1:] &= ~contact[:-1]
    starts[0] = False
    ks, legs = np.nonzero(starts)
    assert len(ks) > 0
    expect = touchdown_footholds(robot, surf, state, anchor, cmd, gait.t_stance, legs, dt * ks)
    np.testing.assert_allclose(prob.footholds[ks, legs], expect, rtol=0, atol=1e-12)
    # and on the surface, ahead of the hip along the command
    assert np.all(np.abs(surf.height(expect)) < 1e-12)
    hips = (
        state.p
        + path_displacement(surf, 0.1, cmd, dt * ks)
        + np.einsum(
            "lij,lj->li", desired_rotation(surf, 0.1 + 0.3 * dt * ks), robot.hip_array[legs]
        )
    )
    forward = (expect - hips) @ (desired_rotation(surf, 0.1)[:, 0])
    assert np.all(forward > 0)


def _pairs(robot, key):
    """Legs grouped by ``key(hip)``."""
    groups = {}
    for i, hip in enumerate(robot.hip_array):
        groups.setdefault(key(hip), []).append(i)
    return list(groups.values())


@pytest.mark.parametrize(
    "gait_name, key",
    [
        ("pace", lambda hip: hip[1] > 0),  # the legs of one side together
        ("bound", lambda hip: hip[0] > 0),  # front pair, hind pair
        ("trot", lambda hip: (hip[0] > 0) == (hip[1] > 0)),  # diagonals
        ("pronk", lambda hip: 0),  # all together
    ],
)
def test_gait_phase_offsets_pair_the_legs_they_name(gait_name, key):
    robot = ROBOTS["quadruped"]
    gait = GAITS["quadruped"][gait_name]
    t = np.linspace(0.0, 2 * gait.period, 400, endpoint=False)
    contact = gait.contact(t)
    groups = _pairs(robot, key)
    for group in groups:
        for leg in group[1:]:
            np.testing.assert_array_equal(contact[:, leg], contact[:, group[0]])
    if len(groups) > 1:  # and the groups are not in step with each other
        assert not np.array_equal(contact[:, groups[0][0]], contact[:, groups[1][0]])


@pytest.mark.parametrize("gait_name", sorted(GAITS["quadruped"]))
def test_time_to_touchdown_is_when_the_schedule_next_puts_the_foot_down(gait_name):
    gait = GAITS["quadruped"][gait_name]
    if gait.t_swing <= 0:
        return  # a standing gait never lifts a foot
    dt = 1e-3
    for t in np.linspace(0.0, gait.period, 37, endpoint=False):
        wait = gait.time_to_touchdown(t)
        now = gait.contact(np.array([t]))[0]
        np.testing.assert_array_equal(wait[now], 0.0)  # a leg in stance is down already
        for leg in np.flatnonzero(~now):
            times = t + dt * np.arange(1, int(gait.period / dt) + 2)
            first = times[np.argmax(gait.contact(times)[:, leg])]
            assert wait[leg] == pytest.approx(first - t, abs=1.5 * dt), (t, leg)


@pytest.mark.parametrize(
    "robot, gait_name",
    [(r, g) for r in GAITS for g in GAITS[r] if GAITS[r][g].t_swing > 0],
)
def test_the_contact_schedule_is_the_phase_test_in_whole_ticks(robot, gait_name):
    """``frac(t / T + offset_i) < T_stance / T`` with t, T, T_stance and the offsets counted in
    ticks of 1 ms (the module docstring of gaits), at times on and off the ticks, negative too."""
    gait = GAITS[robot][gait_name]
    t = np.concatenate([np.arange(-2000, 3000) * 7e-4 + 1.3e-4, np.arange(-60, 60) * 5e-4])
    period = round(gait.period / 1e-3)
    shift = np.round(np.asarray(gait.offsets) * period).astype(int)
    ticks = np.round(t / 1e-3).astype(int)
    expected = np.mod(ticks[:, None] + shift, period) < round(gait.t_stance / 1e-3)
    np.testing.assert_array_equal(gait.contact(t), expected)
    np.testing.assert_array_equal(gait.contact(t[5]), expected[5:6])
    np.testing.assert_array_equal([gait.contact_at(float(x)) for x in t], expected)


def test_a_standing_gait_has_every_foot_down_at_any_time():
    stands = [g for r in GAITS for g in GAITS[r].values() if g.t_swing <= 0]
    assert stands
    for gait in stands:
        for t in (-1.3, 0.0, 0.0125, 7.7):
            assert gait.contact_at(t).all() and gait.contact_at(t).shape == (gait.n_legs,)
            np.testing.assert_array_equal(gait.contact_at(t), gait.contact([t])[0])


@pytest.mark.parametrize("robot, gait_name", [(r, g) for r in GAITS for g in GAITS[r]])
def test_a_gait_s_windows_are_every_schedule_a_plan_sees(robot, gait_name):
    """Every horizon's schedule over three cycles, starting at multiples of dt, is one of
    ``windows`` (and each window is one of them): what an env's controller meets."""
    gait = GAITS[robot][gait_name]
    windows = gait.windows(12, 0.025)
    assert windows.dtype == bool and windows.shape[1:] == (12, gait.n_legs)
    assert len({w.tobytes() for w in windows}) == len(windows)  # distinct
    steps = 0.025 * np.arange(12)
    seen = {
        gait.contact(j * 0.025 + steps).tobytes() for j in range(int(3 * gait.period / 0.025) + 2)
    }
    assert seen == {w.tobytes() for w in windows}


# -- the reference over relief (reference.follow_ground) against closed forms: a ramp's
# grade, a flight of stairs' pitch, a level grid, and the env's tracking of it
HIPS = ROBOTS["quadruped"].hip_array
H = 0.3
DT = 0.025


def _grid(profile, x0=-2.0, spacing=0.05, n=161):
    xs = x0 + spacing * np.arange(n)
    return HeightField(x0, -1.0, spacing, np.tile(profile(xs), (41, 1)))


def _ref(field, command, p0=(0.0, 0.0, H), yaw=0.0, horizon=12, body=None):
    anchor = ReferenceAnchor(np.array(p0, float), yaw)
    return reference_trajectory(GROUND, anchor, command, horizon, DT, field, HIPS, body)


def _pitch(R):
    return np.arctan2(R[..., 2, 0], R[..., 0, 0])  # the body x axis' climb


@pytest.mark.parametrize("grade", [0.1, 0.35])
def test_on_a_uniform_slope_the_reference_lies_on_it_at_the_height_along_its_normal(grade):
    field = _grid(lambda xs: grade * (xs + 2.0))
    ref = _ref(field, Command(0.5, 0.0, 0.0, H))
    theta = np.arctan(grade)
    np.testing.assert_allclose(_pitch(ref.R), theta, atol=1e-9)
    ground = grade * (ref.p[:, 0] + 2.0)
    np.testing.assert_allclose(ref.p[:, 2], ground + H * np.cos(theta), atol=1e-9)
    # v_d climbs the slope at the command's speed: its rise is grade × v_x
    np.testing.assert_allclose(ref.v[:, 2], grade * 0.5, atol=1e-9)
    np.testing.assert_allclose(ref.w, 0.0, atol=1e-9)  # a constant tilt: no turn


def test_a_flight_of_stairs_is_a_ramp_at_its_pitch():
    """Averaged over GROUND_WINDOW (one tread), stairs of step s and tread t are the ramp
    of grade s / t through the treads' middles: the pitch is that grade's wherever every hip
    is over the flight."""
    step, tread = 0.12, GROUND_WINDOW
    field = _grid(lambda xs: step * np.clip(np.floor((xs + 1.0) / tread) + 1, 0, 12))
    for x in np.linspace(0.0, 0.6, 7):
        ref = _ref(field, Command(0.0, 0.0, 0.0, H), p0=(x, 0.0, H), horizon=0)
        np.testing.assert_allclose(_pitch(ref.R[0]), np.arctan(step / tread), atol=1e-9)


def test_on_a_level_grid_the_turning_reference_is_the_command_s():
    field = _grid(lambda xs: np.full_like(xs, 0.07))
    cmd = Command(0.6, 0.1, 0.8, H)
    ref = _ref(field, cmd, yaw=0.4)
    flat = reference_trajectory(GROUND, ReferenceAnchor(np.array([0, 0, H]), 0.4), cmd, 12, DT)
    np.testing.assert_allclose(ref.R, flat.R, atol=1e-12)
    np.testing.assert_allclose(ref.p, flat.p + [0.0, 0.0, 0.07], atol=1e-12)
    np.testing.assert_allclose(ref.v, flat.v, atol=1e-12)
    # w_d from the manifold differences of R_d is the yaw rate about the normal
    np.testing.assert_allclose(ref.w, flat.w, atol=1e-9)


def test_the_ground_is_read_under_the_body_not_the_leading_point():
    grade = 0.3
    field = _grid(lambda xs: grade * (xs + 2.0))
    body = np.array([0.0, 0.0, H])
    ahead = _ref(field, Command(1.0, 0.0, 0.0, H), p0=(0.25, 0.0, H), body=body)
    own = _ref(field, Command(1.0, 0.0, 0.0, H), p0=(0.25, 0.0, H))
    lead = ahead.p[:, 0] - body[0]
    np.testing.assert_allclose(own.p[:, 2] - ahead.p[:, 2], grade * 0.25, atol=1e-9)
    np.testing.assert_allclose(lead, own.p[:, 0] - body[0], atol=1e-12)


def test_a_cross_slope_raises_the_reference_but_never_rolls_it():
    """Ground rising to the left (across the heading): the reference keeps its roll at zero
    and stands at the height over the mean ground under the hips; a slope along the heading
    pitches it. The roll-and-pitch fit would roll it by atan(grade)."""
    grade = 0.3
    xs = -2.0 + 0.05 * np.arange(161)
    ys = -1.0 + 0.05 * np.arange(41)
    field = HeightField(-2.0, -1.0, 0.05, np.tile(grade * (ys + 1.0)[:, None], (1, len(xs))))
    ref = _ref(field, Command(0.5, 0.0, 0.0, H))
    np.testing.assert_allclose(ref.R, np.broadcast_to(np.eye(3), ref.R.shape), atol=1e-12)
    np.testing.assert_allclose(ref.p[:, 2], grade * 1.0 + H, atol=1e-9)
    np.testing.assert_allclose(ref.w, 0.0, atol=1e-9)


def test_follow_ground_refuses_nothing_on_a_single_hip_and_keeps_it_level():
    field = _grid(lambda xs: 0.2 * (xs + 2.0))
    R = np.broadcast_to(np.eye(3), (3, 3, 3)).copy()
    z = np.zeros((3, 3))
    p = np.array([[0.0, 0.0, H], [0.1, 0.0, H], [0.2, 0.0, H]])
    Rn, _, pn, _ = follow_ground(field, GROUND.normal, H, R, z, p, z, np.zeros((1, 3)), DT)
    np.testing.assert_allclose(Rn, R, atol=1e-12)  # one hip: no line to pitch onto
    np.testing.assert_allclose(pn[:, 2], H + field.elevation(p), atol=1e-9)


def test_the_env_tracks_the_ground_following_reference_over_relief():
    """On stairs the tracking (rewards, errors, the tilt test, the observation) is against
    the reference the planner follows: R_d tilted, the point raised onto the ground."""
    env = gym.make(
        "so3loco/Quadruped-v0", command=(1.0, 0.0, 0.0), terrain="stairs", terrain_level=9
    )
    env.reset(seed=0)
    u = env.unwrapped
    zero = np.zeros(env.action_space.shape, np.float32)
    for _ in range(50):  # onto the first flight
        env.step(zero)
    loop = u.loop
    R_d, v_d, err = loop.tracking()
    ref = reference_trajectory(
        GROUND, loop.anchor, loop.command, 1, loop.dt, u.terrain, u.robot.hip_array, loop.state.p
    )
    np.testing.assert_allclose(R_d, ref.R[0], atol=1e-12)
    np.testing.assert_allclose(loop.desired_point(), ref.p[0], atol=1e-12)
    assert _pitch(R_d) > 0.1  # climbing
    assert loop.desired_point()[2] > loop.anchor.p[2] + 0.1


@pytest.mark.parametrize("env_id", ["so3loco/Quadruped-v0", "so3loco/QuadrupedSRB-v0"])
def test_flat_ground_never_runs_the_ground_following_code(env_id, monkeypatch):
    """The plane's path stays the one it was (the recorded flat episodes of test_behaviour
    hold to 1e-6): no ground is read, no foothold settled, on flat ground; on stairs the
    same patch is hit, so it watches the right calls."""
    import so3loco.controller.planner.reference as reference
    from so3loco.controller.terrain import HeightField as Field

    def boom(*args, **kwargs):
        raise AssertionError("terrain code on the plane's path")

    monkeypatch.setattr(reference, "follow_ground", boom)
    monkeypatch.setattr(Field, "settle", boom)

    def episode(**kwargs):
        env = gym.make(env_id, command=(1.0, 0.0, 0.0), **kwargs)
        zero = np.zeros(env.action_space.shape, np.float32)
        env.reset(seed=1)
        for _ in range(40):
            env.step(zero)
        env.close()

    episode()
    with pytest.raises(AssertionError, match="plane's path"):
        episode(terrain="stairs", terrain_level=9)
