"""The step's compiled summary (fall, errors, reward terms, observation blocks) against the
definitions written out here in numpy (termination's, rewards' and observation's docstrings),
at every step of episodes and on made-up states that hit every fall reason."""

import gymnasium as gym
import numpy as np
import pytest

import so3loco.envs  # noqa: F401
from so3loco.controller import BodyState, so3
from so3loco.envs.rewards import WEIGHTS
from so3loco.envs.step_summary import TERMS
from so3loco.envs.termination import COS_TILT, FALL_REASONS, LOW


def oracle(env, forces):
    """``(fall reason, errors, weighted terms, state blocks)`` of the env's state, from the
    modules' docstrings."""
    s = env.loop.state
    R_d, v_d, err = env.loop.tracking()
    p_d = env.loop.anchor.p
    h = float(env.terrain.height(s.p))
    h_ref = float(env.surface.height(p_d))
    h_d = env.loop.height
    low = LOW * min(h_d, h_ref)  # 0.4 of h, or of the reference's own height where lower
    if not all(np.isfinite(a).all() for a in (s.R, s.w, s.p, s.v)):
        fall = "nonfinite"
    elif h < low:
        fall = "height_low"
    elif h - h_ref > env.robot.leg_length:
        fall = "detached"
    elif s.R[:, 2] @ R_d[:, 2] < COS_TILT:
        fall = "tilted"
    elif s.p[2] < low:
        fall = "floor"
    else:
        fall = None
    errors = {
        "velocity": np.linalg.norm(s.v - v_d),
        "orientation": np.linalg.norm(err),
        "position": np.linalg.norm(s.p - p_d),
    }
    raw = {
        "velocity": np.exp(-np.sum((s.v - v_d) ** 2) / 0.25),
        "orientation": np.exp(-np.sum(err**2) / 0.1),
        "height": np.exp(-((h - h_d) ** 2) / 0.005),
        "force": np.sum(np.asarray(forces) ** 2) / (env.robot.mass * 9.81) ** 2,
        "alive": 1.0,
    }
    phase = 2 * np.pi * ((env.loop.clock / env.gait.period) % 1.0)
    blocks = {
        "orientation": (env.surface.frame.T @ s.R).ravel(),
        "ang_vel": s.w,
        "lin_vel": s.R.T @ s.v,
        "height": [h],
        "orient_error": err,
        "pos_error": s.R.T @ (s.p - p_d),
        "feet": ((env.loop.feet - s.p) @ s.R).ravel(),
        "contact": env.loop.contact.astype(float),
        "phase": [np.sin(phase), np.cos(phase)],
    }
    return fall, errors, {k: WEIGHTS[k] * raw[k] for k in raw}, blocks


EPISODES = [
    ("so3loco/QuadrupedSRB-v0", {}),
    ("so3loco/QuadrupedWallSRB-v0", {}),
    ("so3loco/TripodSRB-v0", {"obs_blocks": ("last_action", "height_scan")}),
    ("so3loco/QuadrupedSRB-v0", {"terrain": "rough", "terrain_level": 6, "terrain_aware": True}),
    ("so3loco/QuadrupedBackflipSRB-v0", {}),
    ("so3loco/QuadrupedSideBackFlipSRB-v0", {}),
    ("so3loco/QuadrupedFloorToWallSRB-v0", {}),
    ("so3loco/Quadruped-v0", {"obs_blocks": ("joints",)}),
]


def _assert_summary_is_reference(env, forces):
    code, errors, raw = env._summarize(forces)
    fall, errors_ref, terms_ref, blocks = oracle(env, forces)
    assert (None if code < 0 else FALL_REASONS[code]) == fall
    if fall == "nonfinite":
        return fall
    np.testing.assert_allclose(errors, list(errors_ref.values()), rtol=1e-12, atol=1e-12)
    weighted = [WEIGHTS[k] * r for k, r in zip(TERMS, raw, strict=True)]
    np.testing.assert_allclose(weighted, [terms_ref[k] for k in TERMS], rtol=1e-12, atol=1e-12)
    obs = env._observation()
    for name, value in blocks.items():
        np.testing.assert_allclose(obs[env.obs_layout[name]], value, rtol=1e-6, atol=1e-6)
    return fall


@pytest.mark.parametrize(("env_id", "kwargs"), EPISODES)
def test_summary_is_the_definitions_at_every_step(env_id, kwargs):
    env = gym.make(env_id, action_mode="residual", **kwargs).unwrapped
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(40):
        obs, _, terminated, _, info = env.step(rng.uniform(-0.5, 0.5, env.action_space.shape))
        fall = _assert_summary_is_reference(env, info["forces"])
        assert fall == info.get("fall_reason")
        if terminated:
            env.reset()
    env.close()


@pytest.mark.parametrize("env_id", ["so3loco/QuadrupedSRB-v0", "so3loco/QuadrupedWallSRB-v0"])
def test_summary_finds_every_fall_reason_as_defined(env_id):
    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    start, seen = env.loop.state, set()
    forces = rng.normal(0.0, 50.0, (4, 3))
    for _ in range(400):
        R = so3.exp(rng.normal(0.0, 1.2, 3))
        p = start.p + rng.normal(0.0, 0.3, 3)
        if rng.random() < 0.2:  # near the floor, z = 0
            p[2] = rng.uniform(0.0, 0.2)
        if rng.random() < 0.05:
            p[rng.integers(3)] = np.nan
        env.loop.state = BodyState(R, rng.normal(0, 1, 3), p, rng.normal(0, 1, 3))
        seen.add(_assert_summary_is_reference(env, forces))
    # on the ground "floor" is "height_low", found first
    wall = env_id == "so3loco/QuadrupedWallSRB-v0"
    assert seen == set(FALL_REASONS) - (set() if wall else {"floor"}) | {None}
    env.close()


def test_a_flip_s_crouch_at_the_fall_line_is_no_fall_but_the_ground_is():
    """A back-flip's reference crouches to 0.4 h (0.12 m): a COM just below it, the trunk
    still 7 cm off the ground, is no fall while the reference is that low; at the stand's
    height the same COM is one (``height_low``), and near the ground it is in the crouch."""
    env = gym.make("so3loco/QuadrupedBackflipSRB-v0").unwrapped
    env.reset(seed=0)
    while env.loop.clock < 0.449:  # to the end of the crouch
        env.step(np.zeros(env.action_space.shape))
    s = env.loop.state
    assert env.loop.anchor.p[2] == pytest.approx(0.12, abs=0.005)
    env.loop.state = BodyState(s.R, s.w, s.p * [1, 1, 0] + [0, 0, 0.11], s.v)
    assert _assert_summary_is_reference(env, np.zeros((4, 3))) is None
    env.loop.state = BodyState(s.R, s.w, s.p * [1, 1, 0] + [0, 0, 0.04], s.v)
    assert _assert_summary_is_reference(env, np.zeros((4, 3))) == "height_low"
    env.loop.anchor.p = env.loop.anchor.p * [1, 1, 0] + [0, 0, 0.3]
    env.loop.state = BodyState(s.R, s.w, s.p * [1, 1, 0] + [0, 0, 0.11], s.v)
    assert _assert_summary_is_reference(env, np.zeros((4, 3))) == "height_low"
    env.close()
