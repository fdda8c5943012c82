"""The convex MPC's QP by DAQP's C solver from compiled code against the same QP handed to
``daqp.solve`` in Python (the oracle back-end of ``test_nmpc_routes``)."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from test_nmpc_routes import PythonDAQP

import so3loco.envs  # noqa: F401
from so3loco.controller import (
    CONTROLLERS,
    BodyState,
    ConvexMPC,
    default_settings,
    make_controller,
)
from so3loco.controller.mpc.daqp_c import DAQP_C_API


def _pair(u, cfg):
    ours = make_controller("convex_mpc", u.robot, cfg, u.surface, u.gait)
    theirs = make_controller("convex_mpc_numba", u.robot, cfg, u.surface, u.gait)  # an alias
    theirs.workspace.backend = PythonDAQP()
    assert type(ours) is ConvexMPC is type(theirs)
    assert ours.compiled_qp and not theirs.compiled_qp
    return ours, theirs


CASES = [
    ("so3loco/QuadrupedSRB-v0", dict(command=(1.5, 0.0, 0.5), push_force=(0.0, 100.0)), {}),
    ("so3loco/QuadrupedSRB-v0", dict(gait="stand", command=(0.0, 0.0, 0.0)), {}),
    ("so3loco/QuadrupedWallSRB-v0", {}, dict(frame="world")),
    ("so3loco/QuadrupedWallSRB-v0", {}, dict(frame="surface")),
    ("so3loco/QuadrupedBackflipSRB-v0", {}, dict(chart="yxz")),
    ("so3loco/QuadrupedFloorToWallSRB-v0", {}, dict(chart="yxz")),
    ("so3loco/QuintapedSRB-v0", {}, {}),
]


def _problems(env_id, kwargs, steps=60):
    env = gym.make(env_id, action_mode="residual", **kwargs)  # the NMPC drives
    env.reset(seed=5)
    u = env.unwrapped
    for _ in range(steps):
        _, _, term, _, _ = env.step(np.zeros(env.action_space.shape, np.float32))
        if term:
            break
        yield u, u.state, u.plan_problem()


@pytest.mark.skipif(not DAQP_C_API, reason="the compiled QP needs DAQP 0.11's C layout")
@pytest.mark.parametrize("env_id, kwargs, settings", CASES)
def test_the_compiled_qp_solves_as_daqp_from_python(env_id, kwargs, settings):
    ours = theirs = None
    count = 0
    for u, state, problem in _problems(env_id, kwargs):
        if ours is None:
            cfg = default_settings("convex_mpc", u.surface, u.gait, **settings)
            ours, theirs = _pair(u, cfg)
        a, b = ours.solve(state, problem), theirs.solve(state, problem)
        np.testing.assert_allclose(a.forces, b.forces, rtol=0, atol=1e-6)
        assert a.status == "converged" == b.status.split(" ")[0] and not a.fallback
        assert a.cost == pytest.approx(b.cost, rel=1e-9, abs=1e-9)
        for name in ("R", "w", "p", "v"):
            np.testing.assert_allclose(
                getattr(a.states, name), getattr(b.states, name), rtol=0, atol=1e-9
            )
        count += 1
    assert count >= 30


@pytest.mark.skipif(not DAQP_C_API, reason="the compiled QP needs DAQP 0.11's C layout")
def test_a_failed_qp_falls_back_to_the_shifted_plan_on_either_route():
    u, state, problem = next(_problems("so3loco/QuadrupedSRB-v0", {}))
    cfg = default_settings("convex_mpc", u.surface, u.gait)
    ours, theirs = _pair(u, cfg)
    for c in (ours, theirs):
        c.solve(state, problem)  # a last plan to fall back on
    # a negative f_max: no normal force meets f_min ≤ f_n ≤ f_max
    bad = dataclasses.replace(problem.limits, fn_max=-50.0)
    broken = dataclasses.replace(problem, limits=bad)
    a, b = ours.solve(state, broken), theirs.solve(state, broken)
    assert a.fallback and b.fallback
    assert a.status.startswith("qp_failed") and b.status.startswith("qp_failed")
    np.testing.assert_allclose(a.forces, b.forces, rtol=0, atol=1e-9)
    assert np.all(np.isfinite(a.forces))
    nan = BodyState(state.R, state.w, state.p * np.nan, state.v)
    with pytest.raises(ValueError, match="finite"):
        ours.solve(nan, problem)
    assert "convex_mpc" in CONTROLLERS and "convex_mpc_numba" not in CONTROLLERS
