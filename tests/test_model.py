"""The model and the constraints without the solver: closed forms and tight rows."""

import dataclasses

import numpy as np
import pytest
from test_nmpc import _problem

from so3loco.controller import GROUND, ROBOTS, WALL, BodyState, ForceLimits, make_controller, so3
from so3loco.controller.dynamics import GRAVITY, SRBModel, rollout
from so3loco.controller.mpc.base import force_reference, shifted_warm_start


def _model(dt=0.025):
    robot = ROBOTS["quadruped"]
    return SRBModel(robot.mass, np.diag(robot.inertia), dt)


def test_rollout_without_forces_is_closed_form_free_fall_and_torque_free_spin():
    model = _model()
    N = 12
    w0 = np.array([0.0, 0.0, 2.0])  # about a principal axis: ω stays constant
    R0 = so3.exp(np.array([0.1, -0.2, 0.3]))
    x0 = BodyState(R=R0, w=w0, p=np.array([0.1, 0.2, 0.5]), v=np.array([1.0, -0.5, 2.0]))
    traj = rollout(model, x0, np.zeros((N, 4, 3)), np.zeros((N, 4, 3)))
    for k in range(N + 1):
        t = k * model.dt
        np.testing.assert_allclose(traj.v[k], x0.v + GRAVITY * t, rtol=0, atol=1e-12)
        np.testing.assert_allclose(
            traj.p[k], x0.p + x0.v * t + 0.5 * GRAVITY * t * t, rtol=0, atol=1e-12
        )
        np.testing.assert_allclose(traj.w[k], w0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(traj.R[k], R0 @ so3.exp(w0 * t), rtol=0, atol=1e-12)


def test_rollout_with_a_constant_force_through_the_com_accelerates_by_f_over_m():
    model = _model()
    N = 8
    F = np.zeros((N, 4, 3))
    F[:, :2] = [3.0, -4.0, 250.0]  # two feet, lever arms zero: no torque
    x0 = BodyState(R=np.eye(3), w=np.zeros(3), p=np.zeros(3), v=np.zeros(3))
    traj = rollout(model, x0, F, np.zeros((N, 4, 3)))
    acc = F[0].sum(axis=0) / model.mass + GRAVITY
    t = N * model.dt
    np.testing.assert_allclose(traj.v[-1], acc * t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.p[-1], 0.5 * acc * t * t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.w, 0.0, rtol=0, atol=1e-15)


@pytest.mark.parametrize("surface", [GROUND, WALL], ids=["ground", "wall"])
def test_every_box_corner_maps_onto_the_constraint_rows_it_makes_tight(surface):
    limits = ForceLimits.of(ROBOTS["quadruped"], surface)
    C, lo, hi = limits.rows()
    for a in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3):
        f = limits.from_unit(a)
        row = C @ f
        assert np.all(row >= lo - 1e-9) and np.all(row <= hi + 1e-9)
        # a_n = ±1: the normal row sits on f_n,min or f_max
        assert row[4] == pytest.approx(limits.fn_max if a[2] > 0 else limits.fn_min, abs=1e-9)
        # a_t = ±1: t·f − μ n·f = μ f_pull (or t·f + μ n·f = −μ f_pull): a pyramid face
        mp = limits.mu * limits.f_pull
        for axis, (minus, plus) in enumerate(((0, 1), (2, 3))):
            if a[axis] > 0:
                assert row[minus] == pytest.approx(mp, abs=1e-9)
            else:
                assert row[plus] == pytest.approx(-mp, abs=1e-9)
        if limits.mu * (f @ surface.normal + limits.f_pull) > 0:  # else the pyramid is a point
            np.testing.assert_allclose(limits.to_unit(f), a, rtol=0, atol=1e-12)


@pytest.mark.parametrize("surface", [GROUND, WALL], ids=["ground", "wall"])
def test_projection_keeps_feasible_forces_and_puts_others_on_the_boundary(surface):
    limits = ForceLimits.of(ROBOTS["quadruped"], surface)
    C, lo, hi = limits.rows()
    rng = np.random.default_rng(0)
    S = surface.frame
    inside = limits.from_unit(rng.uniform(-0.9, 0.9, (20, 3)))
    np.testing.assert_allclose(
        limits.project(inside, np.ones(20, bool)), inside, rtol=0, atol=1e-12
    )
    outside = S @ np.array([5.0 * limits.fn_max, 0.0, 0.5 * limits.fn_max])  # far too tangential
    f = limits.project(outside[None], np.array([True]))[0]
    row = C @ f
    assert row[0] == pytest.approx(limits.mu * limits.f_pull, abs=1e-9)  # on the t₁ face
    assert f @ surface.normal == pytest.approx(0.5 * limits.fn_max)  # its normal part kept
    np.testing.assert_array_equal(limits.project(outside[None], np.array([False])), 0.0)
    if surface.f_pull > 0:  # the wall's adhesion: a pull up to f_pull is feasible
        assert limits.fn_min == -min(surface.f_pull, ROBOTS["quadruped"].f_max)
        pull = limits.project(-(0.5 * surface.f_pull) * surface.normal[None], np.array([True]))
        np.testing.assert_allclose(
            pull[0], -(0.5 * surface.f_pull) * surface.normal, rtol=0, atol=1e-12
        )


def test_the_weight_force_reference_carries_the_weights_impulse_over_the_horizon():
    rng = np.random.default_rng(1)
    contact = rng.random((10, 4)) < 0.5
    contact[3] = False  # a flight step
    weight = np.array([0.0, 0.0, 43.0 * 9.81])
    F_d = force_reference(contact, weight, "weight")
    np.testing.assert_allclose(F_d.sum(axis=(0, 1)), weight * contact.shape[0], rtol=1e-12)
    np.testing.assert_array_equal(F_d[~contact], 0.0)
    share = F_d[contact]
    np.testing.assert_allclose(share, np.broadcast_to(share[0], share.shape))
    np.testing.assert_array_equal(force_reference(contact, weight, "zero"), 0.0)
    np.testing.assert_array_equal(force_reference(np.zeros((5, 4), bool), weight, "weight"), 0.0)


def test_the_warm_start_is_the_last_plan_shifted_with_the_stance_share_where_empty():
    from so3loco.controller.problem import MPCProblem, Reference

    robot = ROBOTS["quadruped"]
    N = 6
    contact = np.ones((N, 4), bool)
    contact[:, 1] = False
    ref = Reference(
        np.broadcast_to(np.eye(3), (N + 1, 3, 3)).copy(),
        np.zeros((N + 1, 3)),
        np.zeros((N + 1, 3)),
        np.zeros((N + 1, 3)),
    )
    problem = MPCProblem(
        contact, np.zeros((N, 4, 3)), np.zeros((N, 4, 3)), ref, ForceLimits.of(robot, GROUND)
    )
    weight = np.array([0.0, 0.0, 300.0])
    cold = shifted_warm_start(None, problem, weight)
    np.testing.assert_allclose(cold[:, [0, 2, 3]], np.broadcast_to(weight / 3, (N, 3, 3)))
    np.testing.assert_array_equal(cold[:, 1], 0.0)
    last = np.zeros((N, 4, 3))
    last[:, :, 2] = 50.0 + np.arange(N)[:, None]
    warm = shifted_warm_start(last, problem, weight)
    np.testing.assert_allclose(warm[:-1, [0, 2, 3], 2], last[1:, [0, 2, 3], 2])
    np.testing.assert_allclose(warm[-1, [0, 2, 3], 2], last[-1, [0, 2, 3], 2])


def test_the_quadruped_is_table_i():
    """The paper's Table I (docs/paper.md): the robot data the results rest on."""
    q = ROBOTS["quadruped"]
    assert (q.mass, tuple(q.inertia), q.leg_length) == (43.0, (0.41, 2.1, 2.1), 0.34)
    assert (q.f_min, q.f_max, q.mu) == (10.0, 666.0, 0.6)
    assert tuple(q.body_size[:2]) == (0.6, 0.256)
    hips = q.hip_array
    assert hips.shape == (4, 3)
    # hips at the corners of the 0.6 × 0.256 m body, one per quadrant
    np.testing.assert_allclose(
        np.abs(hips[:, :2]), np.tile([0.3, 0.128], (4, 1)), rtol=0, atol=1e-12
    )
    assert len({(np.sign(x), np.sign(y)) for x, y, _ in hips}) == 4


def test_rotation_rollout_is_11a_11b_with_a_full_inertia_and_torques():
    """(11a) R_{k+1} = R_k Exp(ω_k Δt), (11b) ω_{k+1} = ω_k + Δt I⁻¹(Rᵀτ − ω × Iω), written
    out with matrices, against the rollout's unrolled floats (an inertia with products)."""
    rng = np.random.default_rng(2)
    A = rng.normal(size=(3, 3))
    inertia = np.diag([0.4, 2.0, 2.2]) + 0.05 * (A + A.T)
    model = SRBModel(43.0, inertia, 0.025)
    N = 9
    F = rng.normal(scale=50.0, size=(N, 4, 3))
    r = rng.normal(scale=0.3, size=(N, 4, 3))
    x0 = BodyState(
        R=so3.exp(rng.normal(size=3)), w=rng.normal(size=3), p=np.zeros(3), v=np.zeros(3)
    )
    traj = rollout(model, x0, F, r)
    R, w = x0.R, x0.w
    I_inv = np.linalg.inv(inertia)
    for k in range(N):
        tau = np.cross(r[k], F[k]).sum(axis=0)
        R, w = (
            R @ so3.exp(w * model.dt),
            w + model.dt * I_inv @ (R.T @ tau - np.cross(w, inertia @ w)),
        )
        np.testing.assert_allclose(traj.R[k + 1], R, rtol=0, atol=1e-12)
        np.testing.assert_allclose(traj.w[k + 1], w, rtol=0, atol=1e-12)


@pytest.mark.parametrize("surface", [GROUND, WALL], ids=["ground", "wall"])
def test_to_unit_reads_a_force_above_f_max_against_the_pyramid_at_f_max(surface):
    """A normal force beyond f_max is clipped first: tangential shares are of μ(f_max + f_pull)."""
    limits = ForceLimits.of(ROBOTS["quadruped"], surface)
    cap = limits.mu * (limits.fn_max + limits.f_pull)
    local = np.array([0.5 * cap, -0.25 * cap, 2.0 * limits.fn_max])
    a = limits.to_unit(limits.frame @ local)
    np.testing.assert_allclose(a, [0.5, -0.25, 1.0], rtol=0, atol=1e-12)


def test_solution_stats_leave_wall_clock_times_out_unless_asked():
    robot, state, prob = _problem()
    sol = make_controller("nmpc", robot).solve(state, prob)
    plain = sol.stats()
    assert set(plain) == {"controller", "iterations", "status", "cost", "fallback"}
    assert plain["controller"] == "nmpc" and plain["iterations"] == sol.iterations
    timed = sol.stats(timing=True)
    assert timed == {**plain, "solve_ms": sol.total_ms, "qp_ms": sol.qp_ms}


def test_the_convex_mpc_with_every_foot_in_the_air_solves_no_qp():
    robot, state, prob = _problem()
    flight = dataclasses.replace(prob, contact=np.zeros_like(prob.contact))
    sol = make_controller("convex_mpc", robot).solve(state, flight)
    assert sol.qp_ms == 0.0 and sol.status == "converged" and not sol.fallback
    np.testing.assert_array_equal(sol.forces, 0.0)
