"""The body's reference over relief (controller/ground_reference.py) against closed forms:
a ramp's grade, a flight of stairs' pitch, a level grid, and the env's tracking of it."""

import gymnasium as gym
import numpy as np
import pytest

import so3loco.envs  # noqa: F401
from so3loco.controller import GROUND, ROBOTS, Command, ReferenceAnchor
from so3loco.controller.ground_reference import GROUND_WINDOW, follow_ground
from so3loco.controller.reference import reference_trajectory
from so3loco.controller.terrain import HeightField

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


def test_follow_ground_refuses_nothing_on_a_single_hip_and_keeps_it_level():
    field = _grid(lambda xs: 0.2 * (xs + 2.0))
    R = np.broadcast_to(np.eye(3), (3, 3, 3)).copy()
    z = np.zeros((3, 3))
    p = np.array([[0.0, 0.0, H], [0.1, 0.0, H], [0.2, 0.0, H]])
    Rn, _, pn, _ = follow_ground(field, GROUND.normal, H, R, z, p, z, np.zeros((1, 3)), DT)
    np.testing.assert_allclose(Rn, R, atol=1e-12)  # one hip: no plane to tilt onto
    np.testing.assert_allclose(pn[:, 2], H + field.elevation(p), atol=1e-9)


def test_the_env_tracks_the_ground_following_reference_over_relief():
    """On stairs the tracking (rewards, errors, the tilt test, the observation) is against
    the reference the planner follows: R_d tilted, the point raised onto the ground."""
    env = gym.make("so3loco/Quadruped-v0", command=(1.0, 0.0, 0.0), terrain="stairs",
                   terrain_level=9)  # fmt: skip
    env.reset(seed=0)
    u = env.unwrapped
    zero = np.zeros(env.action_space.shape, np.float32)
    for _ in range(50):  # onto the first flight
        env.step(zero)
    loop = u.loop
    R_d, v_d, err = loop.tracking()
    ref = reference_trajectory(GROUND, loop.anchor, loop.command, 1, loop.dt, u.terrain,
                               u.robot.hip_array, loop.state.p)  # fmt: skip
    np.testing.assert_allclose(R_d, ref.R[0], atol=1e-12)
    np.testing.assert_allclose(loop.desired_point(), ref.p[0], atol=1e-12)
    assert _pitch(R_d) > 0.1  # climbing
    assert loop.desired_point()[2] > loop.anchor.p[2] + 0.1


@pytest.mark.parametrize("env_id", ["so3loco/Quadruped-v0", "so3loco/QuadrupedSRB-v0"])
def test_flat_ground_never_runs_the_ground_following_code(env_id, monkeypatch):
    """The plane's path stays the one it was (the recorded flat episodes of test_behaviour
    hold to 1e-6): no ground is read, no foothold settled, on flat ground; on stairs the
    same patch is hit, so it watches the right calls."""
    import so3loco.controller.reference as reference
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
