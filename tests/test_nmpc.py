import numpy as np
import pytest

from so3loco.controller import (
    GAITS,
    GROUND,
    NMPC,
    ROBOTS,
    WALL,
    BodyState,
    Command,
    ForceLimits,
    NMPCConfig,
    PlanSpec,
    ReferenceAnchor,
    get_gait,
    get_robot,
    plan,
)
from so3loco.controller.mpc import qp as qpmod
from so3loco.controller.mpc.qp import QPResult


def _problem(robot_name="quadruped", gait="trot", t=0.0, surface=GROUND, vx=1.0, push_v=0.0):
    robot = get_robot(robot_name)
    g = get_gait(robot_name, gait, wall=surface is WALL)
    start = surface.height(np.zeros(3)) * 0 + np.array(surface.origin) + 0.3 * surface.normal
    state = BodyState(surface.frame.copy(), np.zeros(3), start, np.array([0.0, push_v, 0.0]))
    feet = surface.project(start + robot.hip_array @ surface.frame.T)
    anchor = ReferenceAnchor(start.copy(), 0.0)
    prob = plan(
        PlanSpec(robot, g, surface, 12, 0.025), t, state, feet, anchor, Command(vx, 0, 0, 0.3)
    )
    return robot, state, prob


def _feasible(forces, prob, tol=1e-6):
    C, lo, hi = prob.limits.rows()
    for k, i in zip(*np.nonzero(prob.contact), strict=True):
        val = C @ forces[k, i]
        assert np.all(val >= lo - tol) and np.all(val <= hi + tol), (k, i, val)
    assert np.all(forces[~prob.contact] == 0.0)


@pytest.mark.parametrize("formulation", ["condensed", "sparse"])
@pytest.mark.parametrize("backend", ["daqp", "osqp"])
def test_solve_converges_feasible_and_backends_agree(formulation, backend):
    robot, state, prob = _problem(push_v=0.5)
    ref = NMPC(robot, NMPCConfig()).solve(state, prob)
    sol = NMPC(robot, NMPCConfig(formulation=formulation, backend=backend)).solve(state, prob)
    assert sol.status == "converged"
    assert np.all(np.isfinite(sol.forces))
    _feasible(sol.forces, prob, tol=1e-3)
    # every combination lands on the same optimum (OSQP to its tolerance)
    assert np.max(np.abs(sol.forces - ref.forces)) < 2.0
    assert sol.cost <= ref.cost * 1.01 + 1e-9


def test_iterations_lower_the_cost():
    robot, state, prob = _problem(push_v=0.8)
    one = NMPC(robot, NMPCConfig(max_iterations=1, tolerance=0.0)).solve(state, prob)
    many = NMPC(robot, NMPCConfig(max_iterations=10, tolerance=1e-3)).solve(state, prob)
    assert many.cost < one.cost
    assert many.iterations > 1


@pytest.mark.parametrize("gait", ["stand", "trot", "gallop"])
def test_with_no_backtracks_allowed_the_full_newton_steps_are_still_tried(gait):
    """``max_backtracks=0`` tries t = 1 once per iteration; where the default needs no
    backtracking, it gives the same solve."""
    robot, state, prob = _problem(gait=gait)
    full = NMPC(robot, NMPCConfig(max_backtracks=0)).solve(state, prob)
    default = NMPC(robot).solve(state, prob)
    assert full.status == default.status == "converged"
    assert full.iterations == default.iterations
    np.testing.assert_array_equal(full.forces, default.forces)


def test_two_step_prox_equals_one_constrained_qp():
    """NOTES: prox_H(U − H⁻¹J) is the one constrained GN QP (39)–(44)."""
    import daqp

    rng = np.random.default_rng(0)
    n = 12
    M = rng.normal(size=(n, n))
    H = M @ M.T + n * np.eye(n)
    J = rng.normal(size=n) * 10
    U = rng.normal(size=n)
    A = rng.normal(size=(6, n))
    hi = A @ U + rng.uniform(0.1, 1.0, 6)
    lo = A @ U - rng.uniform(0.1, 1.0, 6)
    # one QP in δU
    d1, *_ = daqp.solve(H, J, A, hi - A @ U, lo - A @ U)
    # unconstrained GN step, then the H-scaled projection of U + δU_GN onto C
    v = U - np.linalg.solve(H, J)
    z, *_ = daqp.solve(H, -H @ v, A, hi, lo)
    np.testing.assert_allclose(np.asarray(d1), np.asarray(z) - U, rtol=0, atol=1e-8)


class _FailingBackend:
    name = "failing"

    def solve(self, qp):
        return QPResult(None, False, 0, 0.0, "forced failure")


def test_qp_failure_falls_back_to_shifted_plan_with_finite_forces():
    robot, state, prob = _problem()
    mpc = NMPC(robot)
    first = mpc.solve(state, prob)
    _, _, prob2 = _problem(t=0.025)
    mpc.backend = _FailingBackend()
    sol = mpc.solve(state, prob2)
    assert sol.fallback and sol.status.startswith("qp_failed")
    assert np.all(np.isfinite(sol.forces))
    _feasible(sol.forces, prob2)
    # the fallback is the last plan shifted by one step where the schedule agrees
    both = prob2.contact[:-1] & first.forces[1:].any(axis=-1)
    np.testing.assert_allclose(sol.forces[:-1][both], first.forces[1:][both], rtol=0, atol=1e-9)


def test_non_finite_state_raises_and_keeps_warm_start():
    robot, state, prob = _problem()
    mpc = NMPC(robot)
    mpc.solve(state, prob)
    last = mpc.workspace.last.copy()
    bad = BodyState(state.R, np.array([np.nan, 0, 0]), state.p, state.v)
    with pytest.raises(ValueError, match="state w"):
        mpc.solve(bad, prob)
    np.testing.assert_array_equal(mpc.workspace.last, last)


def test_bad_names_raise_with_valid_choices():
    with pytest.raises(ValueError, match="valid robots"):
        get_robot("hexapod")
    with pytest.raises(ValueError, match="valid gaits"):
        get_gait("quadruped", "moonwalk")
    with pytest.raises(ValueError, match="valid backends"):
        NMPCConfig(backend="gurobi")
    with pytest.raises(ValueError, match="valid"):
        NMPCConfig(formulation="banded")
    with pytest.raises(ValueError, match="valid backends"):
        qpmod.make_backend("cvxopt")


def test_wall_constraints_allow_pulling():
    lim = ForceLimits.of(get_robot("quadruped"), WALL)
    assert lim.fn_min == -666.0
    f_pull = -300.0 * WALL.normal  # pulling into the wall
    proj = lim.project(f_pull[None], np.array([True]))[0]
    np.testing.assert_allclose(proj, f_pull)


def test_action_map_roundtrip():
    rng = np.random.default_rng(3)
    for surface in (GROUND, WALL):
        lim = ForceLimits.of(get_robot("quadruped"), surface)
        a = rng.uniform(-1, 1, (50, 3))
        f = lim.from_unit(a)
        np.testing.assert_allclose(lim.to_unit(f), a, rtol=0, atol=1e-12)
        np.testing.assert_allclose(lim.project(f, np.ones(50, bool)), f, rtol=0, atol=1e-9)


@pytest.mark.parametrize("robot_name", sorted(GAITS))
def test_every_gait_can_carry_the_weight(robot_name):
    robot = ROBOTS[robot_name]
    for gait in GAITS[robot_name].values():
        assert len(gait.offsets) == robot.n_legs
        assert gait.support_margin(robot) >= 2.0, (robot_name, gait.name)


def test_gallop_has_aerial_phases_and_trot_pairs_diagonals():
    g = get_gait("quadruped", "gallop")
    c = g.contact(np.arange(0, 0.3, 0.001))
    assert np.any(~c.any(axis=1))  # an aerial phase
    trot = get_gait("quadruped", "trot").contact(np.arange(0, 0.3, 0.001))
    np.testing.assert_array_equal(trot[:, 0], trot[:, 3])
    np.testing.assert_array_equal(trot[:, 1], trot[:, 2])
    assert not np.any(trot[:, 0] & trot[:, 1])
    assert abs(trot[:, 0].mean() - 1 / 3) < 0.01


def _box_qp(key, n=6, seed=0):
    """min ½‖z − c‖² subject to −1 ≤ z ≤ 1 with c outside the box: the bounds bind."""
    from so3loco.controller.mpc.qp import QP

    c = np.random.default_rng(seed).uniform(-3.0, 3.0, n)
    return QP(key, n, n, -c, -np.ones(n), np.ones(n), np.eye(n), np.eye(n)), np.clip(c, -1, 1)


def test_daqp_warm_starts_from_the_last_active_set_of_a_key_and_keeps_64_keys():
    from so3loco.controller.mpc.qp import DAQPBackend

    backend = DAQPBackend()
    qp, expect = _box_qp(("a",))
    first = backend.solve(qp)
    assert first.ok and first.status == "daqp exitflag 1"
    np.testing.assert_allclose(first.x, expect, rtol=0, atol=1e-9)
    again = backend.solve(_box_qp(("a",))[0])
    assert again.ok and again.iterations < first.iterations  # it starts on the active set
    cold = DAQPBackend().solve(_box_qp(("a",))[0])
    assert cold.iterations == first.iterations
    # another constraint count under the same key: no warm start, no failure
    from so3loco.controller.mpc.qp import QP

    wider = QP(
        ("a",), 6, 6, qp.q, -np.ones(7), np.ones(7), np.eye(6), np.vstack([np.eye(6), np.ones(6)])
    )
    assert backend.solve(wider).ok
    for i in range(64):
        backend.solve(_box_qp(("k", i), seed=i)[0])
    assert (
        len(backend.warm_starts) == 64 and ("a",) not in backend.warm_starts
    )  # the oldest went first
    backend.reset()
    assert backend.solve(_box_qp(("a",))[0]).iterations == first.iterations


def test_osqp_solves_the_box_qp_and_names_its_status_on_failure():
    """OSQP's answer on the box QP, and its own status word in the result either way (the
    NMPC puts it into ``qp_failed (…)``)."""
    from so3loco.controller.mpc.qp import QP, OSQPBackend

    qp, expect = _box_qp(("a",))
    solved = OSQPBackend().solve(qp)
    assert solved.ok and solved.status == "osqp solved"
    np.testing.assert_allclose(solved.x, expect, rtol=0, atol=1e-4)
    # 1 ≤ z₀ ≤ 1 and 2 ≤ z₀ ≤ 2 together: infeasible
    rows = np.vstack([np.eye(6), np.eye(6)[:1]])
    lo = np.r_[np.ones(6), 2.0]
    bad = QP(("b",), 6, 6, qp.q, lo, lo, np.eye(6), rows)
    failed = OSQPBackend().solve(bad)
    assert not failed.ok and failed.x is None
    assert failed.status.startswith("osqp ") and "infeasible" in failed.status
