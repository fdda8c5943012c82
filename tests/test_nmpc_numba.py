"""The compiled NMPC against the numpy reference: the same forces, iterations and status."""

import gymnasium as gym
import numpy as np
import pytest
from test_nmpc import _FailingBackend, _problem

import so3loco.envs  # noqa: F401
from so3loco.controller import NMPC, BodyState, NMPCConfig, gaits_for
from so3loco.controller.nmpc_numba import NumbaNMPC

CASES = [
    (env_id, gait)
    for env_id, robot, wall in (
        ("so3loco/MonopodSRB-v0", "monopod", False),
        ("so3loco/BipedSRB-v0", "biped", False),
        ("so3loco/TripodSRB-v0", "tripod", False),
        ("so3loco/QuadrupedSRB-v0", "quadruped", False),
        ("so3loco/QuintapedSRB-v0", "quintaped", False),
        ("so3loco/QuadrupedWallSRB-v0", "quadruped", True),
    )
    for gait in gaits_for(robot, wall)
]


def _recorded(env_id, steps=30, **kwargs):
    env = gym.make(env_id, action_mode="residual", **kwargs)
    env.reset(seed=1)
    u = env.unwrapped
    out = []
    for _ in range(steps):
        out.append((u.state, u.plan_problem()))
        _, _, term, _, _ = env.step(np.zeros(env.action_space.shape))
        if term:
            break
    return u.robot, out


def _compare(robot, problems, config=None):
    ref, fast = NMPC(robot, config), NumbaNMPC(robot, config)
    for state, prob in problems:
        a, b = ref.solve(state, prob), fast.solve(state, prob)
        np.testing.assert_allclose(b.forces, a.forces, atol=1e-6, rtol=0)
        assert (a.iterations, a.status, a.fallback) == (b.iterations, b.status, b.fallback)
        assert b.cost == pytest.approx(a.cost, rel=1e-9, abs=1e-9)
        np.testing.assert_allclose(b.states.R, a.states.R, atol=1e-9)


@pytest.mark.parametrize("env_id, gait", CASES)
def test_every_robot_gait_and_surface(env_id, gait):
    speed = 0.0 if gait == "stand" else 0.3
    robot, problems = _recorded(env_id, gait=gait, command=(speed, 0.0, 0.0))
    _compare(robot, problems)


def test_near_a_half_turn_and_through_the_flip():
    """Log(R_dᵀR) near θ = π (a start yawed 3.1 rad away) and the back-flip's full turn."""
    env = gym.make("so3loco/QuadrupedSRB-v0", action_mode="residual", command=(0.0, 0.0, 0.0))
    env.reset(seed=2, options={"orientation": (0.0, 0.0, 3.1)})
    u = env.unwrapped
    problems = []
    for _ in range(20):
        problems.append((u.state, u.plan_problem()))
        env.step(np.zeros(12))
    _compare(u.robot, problems)
    robot, flip = _recorded("so3loco/QuadrupedBackflipSRB-v0", steps=60)
    _compare(robot, flip)


def test_other_settings_and_the_osqp_backend():
    robot, problems = _recorded("so3loco/QuadrupedSRB-v0", gait="pace", command=(1.0, 0, 0))
    _compare(robot, problems[:10], NMPCConfig(force_reference="zero", max_iterations=3))
    ref = NMPC(robot, NMPCConfig(backend="osqp"))
    fast = NumbaNMPC(robot, NMPCConfig(backend="osqp"))
    for state, prob in problems[:10]:
        a, b = ref.solve(state, prob), fast.solve(state, prob)
        np.testing.assert_allclose(b.forces, a.forces, atol=1e-6)


def test_contracts_fallback_and_bad_input():
    robot, state, prob = _problem()
    fast = NumbaNMPC(robot)
    first = fast.solve(state, prob)
    _, _, prob2 = _problem(t=0.025)
    fast.backend = _FailingBackend()
    sol = fast.solve(state, prob2)
    assert sol.fallback and sol.status.startswith("qp_failed")
    assert np.all(np.isfinite(sol.forces))
    assert np.any(first.forces != 0)
    bad = BodyState(state.R, np.array([np.nan, 0, 0]), state.p, state.v)
    with pytest.raises(ValueError, match="state w"):
        fast.solve(bad, prob)
    with pytest.raises(ValueError, match="condensed"):
        NumbaNMPC(robot, NMPCConfig(formulation="sparse"))
