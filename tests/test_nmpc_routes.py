"""The NMPC's routes: Algorithm 1's one compiled loop with DAQP's C solver inside, and the same
loop handing each QP to a back-end object in Python. The oracle of the QP is ``daqp.solve``
itself (:class:`PythonDAQP`, a back-end written here), so the compiled call, its warm starts
and the loop's hand-over are each checked against an implementation they do not share."""

import gymnasium as gym
import numba
import numpy as np
import pytest
from test_nmpc import _FailingBackend, _problem

import so3loco.envs  # noqa: F401
from so3loco.controller import (
    NMPC,
    BodyState,
    NMPCConfig,
    gaits_for,
    make_controller,
    prepare_gait,
)
from so3loco.controller.mpc import nmpc as nmpc_module
from so3loco.controller.mpc.daqp_c import daqp_settings, daqp_solve
from so3loco.controller.mpc.qp import QPResult

compiled = pytest.mark.skipif(
    bool(numba.config.DISABLE_JIT),
    reason="compares the compiled DAQP call with daqp.solve from Python; under "
    "NUMBA_DISABLE_JIT=1 (make mutation) there is no compiled call, both are the Python one",
)


class PythonDAQP:
    """A QP back-end of this test: ``daqp.solve`` on the dense QP, cold every time."""

    name = "python_daqp"

    def reset(self):
        pass

    def solve(self, qp):
        import daqp

        H, A = qp.dense()
        sense = np.zeros(len(qp.l), dtype=np.int32)
        sense[qp.l == qp.u] = 5
        x, _, flag, info = daqp.solve(H, qp.q, A, qp.u, qp.l, sense, primal_tol=1e-7)
        ok = flag >= 1 and np.all(np.isfinite(x))
        return QPResult(
            np.array(x) if ok else None,
            bool(ok),
            int(info["iterations"]),
            0.0,
            f"daqp exitflag {flag}",
        )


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
    ref, fast = NMPC(robot, config, backend=PythonDAQP()), NMPC(robot, config)
    assert fast.compiled_qp and not ref.compiled_qp
    for state, prob in problems:
        a, b = ref.solve(state, prob), fast.solve(state, prob)
        np.testing.assert_allclose(b.forces, a.forces, atol=1e-6, rtol=0)
        assert (a.iterations, a.status, a.fallback) == (b.iterations, b.status, b.fallback)
        assert b.cost == pytest.approx(a.cost, rel=1e-9, abs=1e-9)
        np.testing.assert_allclose(b.states.R, a.states.R, rtol=0, atol=1e-9)


@compiled
@pytest.mark.parametrize("env_id, gait", CASES)
def test_every_robot_gait_and_surface(env_id, gait):
    speed = 0.0 if gait == "stand" else 0.3
    robot, problems = _recorded(env_id, gait=gait, command=(speed, 0.0, 0.0))
    _compare(robot, problems)


@compiled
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


@compiled
def test_other_settings_the_osqp_backend_and_the_sparse_form():
    robot, problems = _recorded("so3loco/QuadrupedSRB-v0", gait="pace", command=(1.0, 0, 0))
    _compare(robot, problems[:10], NMPCConfig(force_reference="zero", max_iterations=3))
    compiled = NMPC(robot)
    # (settings, force tolerance N): DAQP on the sparse form lands on the same optimum to its
    # tolerance, OSQP to its own (as tests/test_nmpc.py's backends agree)
    others = [
        (NMPC(robot, NMPCConfig(formulation="sparse")), 1e-4),
        (NMPC(robot, NMPCConfig(backend="osqp")), 2.0),
        (NMPC(robot, NMPCConfig(formulation="sparse", backend="osqp")), 2.0),
    ]
    assert not any(o.compiled_qp for o, _ in others)
    for state, prob in problems[:10]:
        a = compiled.solve(state, prob)
        for other, tol in others:
            b = other.solve(state, prob)
            assert np.isfinite(b.qp_ms)  # the back-end was called from Python
            np.testing.assert_allclose(b.forces, a.forces, rtol=0, atol=tol)


def test_contracts_fallback_and_bad_input():
    robot, state, prob = _problem()
    fast = NMPC(robot)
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


@compiled
def test_the_compiled_daqp_call_equals_daqp_solve():
    import daqp

    rng = np.random.default_rng(0)
    settings = daqp_settings(1e-7)
    for n, m in ((3, 5), (12, 20), (48, 80)):
        M = rng.normal(size=(n, n))
        H = M @ M.T + n * np.eye(n)
        f = rng.normal(size=n) * 10
        A = rng.normal(size=(m, n))
        hi, lo = rng.uniform(0.1, 1.0, m), -rng.uniform(0.1, 1.0, m)
        sense = np.zeros(m, np.int32)
        x, flag, _ = daqp_solve(H, f, A, hi, lo, sense, settings)
        x_ref, _, flag_ref, _ = daqp.solve(H, f, A, hi, lo, sense, primal_tol=1e-7)
        assert flag == flag_ref == 1
        np.testing.assert_allclose(x, x_ref, atol=1e-9, rtol=0)
    # an infeasible problem reports DAQP's failure, not a solution
    A = np.array([[1.0, 0.0], [1.0, 0.0]])
    _, flag, _ = daqp_solve(
        np.eye(2),
        np.zeros(2),
        A,
        np.array([-1.0, 2.0]),
        np.array([-2.0, 1.0]),
        np.zeros(2, np.int32),
        settings,
    )
    assert flag < 0


@compiled
def test_a_qp_failure_inside_the_compiled_loop_falls_back():
    robot, state, prob = _problem()
    fast = NMPC(robot)
    fast.solve(state, prob)
    _, _, prob2 = _problem(t=0.025)
    fast.daqp_settings_buffer.view(np.int32)[11] = 0  # iter_limit = 0: DAQP stops at once
    sol = fast.solve(state, prob2)
    assert sol.fallback and sol.status.startswith("qp_failed (daqp exitflag")
    assert np.all(np.isfinite(sol.forces))


@compiled
def test_without_the_c_api_daqp_is_called_from_python(monkeypatch):
    robot, problems = _recorded("so3loco/QuadrupedSRB-v0", steps=15, command=(1.0, 0, 0))
    compiled = NMPC(robot)
    first = [compiled.solve(s, p) for s, p in problems]
    monkeypatch.setattr(nmpc_module, "DAQP_C_API", False)
    stepwise = NMPC(robot)
    assert not stepwise.compiled_qp
    for (s, p), a in zip(problems, first, strict=True):
        b = stepwise.solve(s, p)
        assert np.isfinite(b.qp_ms) and not np.isfinite(a.qp_ms)  # it went through Python
        np.testing.assert_allclose(b.forces, a.forces, atol=1e-6, rtol=0)
        assert (a.iterations, a.status) == (b.iterations, b.status)


@compiled
def test_warm_started_qps_solve_alike_in_fewer_qp_iterations():
    """Each Gauss-Newton iteration's QP from the last one's active set: the same forces,
    iterations and status as cold QPs, and fewer QP iterations from standstill to 1.5 m/s."""
    robot, problems = _recorded("so3loco/QuadrupedSRB-v0", steps=12, command=(1.5, 0.0, 0.0))
    warm, cold = NMPC(robot), NMPC(robot)
    cold.warm_qp = False
    qp = {"warm": 0, "cold": 0}
    for state, prob in problems:
        a, b = cold.solve(state, prob), warm.solve(state, prob)
        np.testing.assert_allclose(b.forces, a.forces, atol=1e-9, rtol=0)
        assert (a.iterations, a.status, a.fallback) == (b.iterations, b.status, b.fallback)
        assert b.qp_iterations[0] == a.qp_iterations[0]  # a solve's first QP starts cold
        qp["cold"] += sum(a.qp_iterations)
        qp["warm"] += sum(b.qp_iterations)
    assert qp["warm"] < 0.7 * qp["cold"]


@pytest.mark.parametrize("name", ["nmpc", "convex_mpc"])
def test_an_env_s_controller_meets_only_layouts_built_before_its_first_step(name):
    """The env has its controller build the layouts of its gait's schedules at
    construction: two cycles of stepping add none, and prepared solves equal unprepared
    ones to the bit."""
    env = gym.make(
        "so3loco/QuadrupedSRB-v0", action_mode="residual", controller=name, command=(1.0, 0.0, 0.0)
    )
    u = env.unwrapped
    built = dict(u.controller.layouts)
    assert len(built) >= 2
    env.reset(seed=0)
    problems = []
    for _ in range(30):
        problems.append((u.state, u.plan_problem()))
        env.step(np.zeros(12))
    assert u.controller.layouts.keys() == built.keys()
    fresh = make_controller(name, u.robot, u.controller.config)
    prepared = make_controller(name, u.robot, u.controller.config)
    prepare_gait(prepared, u.gait, problems[0][1].limits, problems[0][1].surface_frame)
    for state, prob in problems:
        a, b = fresh.solve(state, prob), prepared.solve(state, prob)
        np.testing.assert_array_equal(a.forces, b.forces)
    env.close()
