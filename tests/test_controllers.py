"""The controller interface: registry, model/workspace split, BLAS threads, the convex MPC."""

import gymnasium as gym
import numpy as np
import pytest
import scipy.linalg
from test_nmpc import _feasible, _problem
from threadpoolctl import threadpool_limits

import so3loco.envs  # noqa: F401
from so3loco.controller import (
    CONTROLLERS,
    NMPC,
    WALL,
    BodyState,
    ConvexMPC,
    ConvexMPCConfig,
    NMPCConfig,
    Solution,
    get_robot,
    make_controller,
    so3,
)
from so3loco.controller import dynamics as dyn
from so3loco.controller.mpc import convex_mpc as cm
from so3loco.controller.mpc.euler import CHARTS, get_chart
from so3loco.controller.mpc.threads import blas_threads

ALL_CONTROLLERS = sorted(CONTROLLERS)


def _recorded(n=30, seed=0, **kwargs):
    """(state, problem) pairs of a closed loop with pushes (the default NMPC acting)."""
    env = gym.make(
        "so3loco/QuadrupedSRB-v0",
        action_mode="residual",
        command=(1.5, 0.0, 0.3),
        push_force=(0.0, 200.0),
        push_interval=0.2,
        push_duration=0.1,
        **kwargs,
    )
    env.reset(seed=seed)
    u = env.unwrapped
    out = []
    for _ in range(n):
        out.append((u.state, u.plan_problem()))
        env.step(np.zeros(12))
    return out


def test_registry_names_and_errors():
    robot = get_robot("quadruped")
    assert {"nmpc", "convex_mpc"} <= set(CONTROLLERS)
    assert isinstance(make_controller("nmpc", robot), NMPC)
    assert isinstance(make_controller("convex_mpc", robot), ConvexMPC)
    with pytest.raises(ValueError, match="valid controllers"):
        make_controller("lqr", robot)
    with pytest.raises(TypeError, match="ConvexMPCConfig"):
        make_controller("convex_mpc", robot, NMPCConfig())
    with pytest.raises(TypeError, match="controller must be"):
        make_controller(3, robot)
    with pytest.raises(ValueError, match="legs"):
        make_controller(NMPC(get_robot("tripod")), robot)
    with pytest.raises(ValueError, match="valid frames"):
        ConvexMPCConfig(frame="body")
    with pytest.raises(ValueError, match="valid charts"):
        ConvexMPCConfig(chart="zxz")


@pytest.mark.parametrize("name", ALL_CONTROLLERS)
def test_reset_controller_equals_fresh(name):
    """reset() clears the whole workspace: warm start, layouts, the QP's warm start."""
    robot = get_robot("quadruped")
    problems = _recorded(40)
    used = make_controller(name, robot)
    for state, prob in problems[:25]:
        used.solve(state, prob)
    used.reset()
    fresh = make_controller(name, robot)
    for state, prob in problems[25:]:
        a, b = used.solve(state, prob), fresh.solve(state, prob)
        np.testing.assert_array_equal(a.forces, b.forces)
        assert a.iterations == b.iterations and a.status == b.status
        assert isinstance(a, Solution) and a.controller == name


@pytest.mark.parametrize("name", ALL_CONTROLLERS)
def test_solve_runs_on_one_blas_thread_and_restores(name, monkeypatch):
    import so3loco.controller.mpc.nmpc as nmpc_module

    # a function each solve calls, spied on to read the BLAS threads from inside
    owner, attr = {
        "convex_mpc": (cm, "condense_convex"),
        "nmpc": (nmpc_module, "gauss_newton"),
    }[name]
    real = getattr(owner, attr)
    seen = []

    def spy(*args, **kwargs):
        seen.append(max(blas_threads().values()))
        return real(*args, **kwargs)

    monkeypatch.setattr(owner, attr, spy)
    robot, state, prob = _problem(push_v=0.5)
    ctrl = make_controller(name, robot)
    with threadpool_limits(limits=2, user_api="blas"):
        assert max(blas_threads().values()) == 2
        ctrl.solve(state, prob)
        assert seen and max(seen) == 1
        assert max(blas_threads().values()) == 2


def test_env_takes_a_controller_and_reports_it():
    env = gym.make(
        "so3loco/QuadrupedSRB-v0",
        action_mode="residual",
        controller="convex_mpc",
        controller_config=ConvexMPCConfig(frame="surface"),
        command=(1.0, 0.0, 0.0),
    )
    env.reset(seed=0)
    assert isinstance(env.unwrapped.controller, ConvexMPC)
    for _ in range(40):
        _, _, term, _, info = env.step(np.zeros(12))
        assert not term and info["mpc"]["controller"] == "convex_mpc"
    with pytest.raises(TypeError, match=r"unexpected keyword arguments \['nmpc_config'\]"):
        gym.make("so3loco/QuadrupedSRB-v0", nmpc_config=NMPCConfig())  # controller_config
    with pytest.raises(ValueError, match="valid controllers"):
        gym.make("so3loco/QuadrupedSRB-v0", controller="pid")


# -- the convex MPC -------------------------------------------------------------------------
@pytest.mark.parametrize("chart", sorted(CHARTS))
def test_chart_round_trip(chart):
    ch = get_chart(chart)
    rng = np.random.default_rng(1)
    theta = rng.uniform(-1.2, 1.2, (50, 3))
    theta[:, ch.large_axis] = rng.uniform(-3.1, 3.1, 50)
    np.testing.assert_allclose(ch.angles(ch.matrix(theta)), theta, rtol=0, atol=1e-10)
    R = so3.exp(rng.normal(size=(3,)))
    np.testing.assert_allclose(ch.matrix(ch.angles(R)), R, rtol=0, atol=1e-10)


def test_discretisation_is_the_matrix_exponential():
    robot = get_robot("quadruped")
    rng = np.random.default_rng(2)
    lever = rng.normal(scale=0.3, size=(4, 3))
    for axis in (1, 2):
        A_c, B_c = cm.continuous(robot.mass, robot.inertia_matrix, axis, 0.7, lever, dyn.GRAVITY)
        A_d, B_d = cm.discretize(A_c, B_c, 0.025)
        n, m = A_c.shape[0], B_c.shape[1]
        M = np.zeros((n + m, n + m))
        M[:n, :n], M[:n, n:] = A_c, B_c
        E = scipy.linalg.expm(M * 0.025)
        np.testing.assert_allclose(A_d, E[:n, :n], rtol=0, atol=1e-12)
        np.testing.assert_allclose(B_d, E[:n, n:], rtol=0, atol=1e-12)


def test_one_step_prediction_matches_the_srb_model():
    """Level body: over one step the convex model moves like the SRB model (11).

    Translation is the same exact step. Rotation: (11a) holds w over the step where the
    convex model integrates ω̇ exactly, and it neglects ω × Iω, so the rates agree to O(Δt)
    and O(|w|²); at Δt = 1 ms they agree to 1 %.
    """
    robot, state, prob = _problem(vx=1.0)
    rng = np.random.default_rng(3)
    yaw = 2.5
    R0 = so3.exp(np.array([0.0, 0.0, yaw]))
    x = BodyState(R0, rng.normal(scale=0.05, size=3), state.p, np.array([0.5, 0.2, 0.0]))
    F = np.zeros((1, 4, 3))
    F[:, prob.contact[0]] = np.array([5.0, -3.0, 215.0])
    ctrl = ConvexMPC(robot)
    x0 = ctrl._state_vector(np.eye(3), x)
    for dt in (0.025, 1e-3):
        model = dyn.SRBModel(robot.mass, robot.inertia_matrix, dt)
        srb = dyn.rollout(model, x, F, prob.lever[:1])
        A_c, B_c = cm.continuous(
            robot.mass, robot.inertia_matrix, 2, yaw, prob.lever[0], dyn.GRAVITY
        )
        A_d, B_d = cm.discretize(A_c, B_c, dt)
        x1 = A_d @ x0 + B_d @ F[0].reshape(-1)
        np.testing.assert_allclose(x1[3:6], srb.p[1], rtol=0, atol=1e-12)  # translation is exact
        np.testing.assert_allclose(x1[9:12], srb.v[1], rtol=0, atol=1e-12)
        if dt == 1e-3:
            rate_w = (srb.R[1] @ srb.w[1] - x0[6:9]) / dt
            # ω × Iω at |w| = 0.05 rad/s is ~0.01 rad/s² about z: the absolute tolerance
            np.testing.assert_allclose((x1[6:9] - x0[6:9]) / dt, rate_w, rtol=1e-2, atol=0.02)
            ang = get_chart("zyx").angles(srb.R[1])
            np.testing.assert_allclose((x1[0:3] - x0[0:3]) / dt, (ang - x0[0:3]) / dt, rtol=1e-2)


def test_convex_mpc_feasible_and_close_to_the_nmpc_on_level_ground():
    robot, state, prob = _problem(push_v=0.5)
    nmpc = NMPC(robot).solve(state, prob)
    sol = ConvexMPC(robot).solve(state, prob)
    assert sol.status == "converged" and not sol.fallback
    _feasible(sol.forces, prob, tol=1e-3)
    # near level and slow, the two models agree: first forces within 2 % of f_max
    assert np.max(np.abs(sol.u0 - nmpc.u0)) < 0.02 * robot.f_max
    assert sol.states.R.shape == (13, 3, 3)


def test_yaw_is_unwrapped_against_the_measured_yaw():
    robot, state, prob = _problem(vx=0.0)
    ctrl = ConvexMPC(robot)
    # measured yaw just below +π, reference just past it (−π + 0.05 after wrapping)
    R_meas = so3.exp(np.array([0.0, 0.0, np.pi - 0.05]))
    R_ref = so3.exp(np.array([0.0, 0.0, np.pi + 0.05]))
    ref = prob.reference
    ref_R = np.broadcast_to(R_ref, ref.R.shape).copy()
    prob2 = type(prob)(
        prob.contact, prob.lever, prob.footholds, type(ref)(ref_R, ref.w, ref.p, ref.v), prob.limits
    )
    x0 = ctrl._state_vector(np.eye(3), BodyState(R_meas, state.w, state.p, state.v))
    x_d = ctrl._reference(np.eye(3), prob2, x0[2])
    np.testing.assert_allclose(x_d[:, 2] - x0[2], 0.1, rtol=0, atol=1e-9)
    sol = ctrl.solve(BodyState(R_meas, state.w, state.p, state.v), prob2)
    # the body turns +0.1 rad the short way: a positive yaw torque, not a spin back
    tau = np.sum(np.cross(prob2.lever[0], sol.u0), axis=0)
    assert tau[2] > 0


@pytest.mark.parametrize("frame", ["world", "surface"])
def test_convex_mpc_on_the_wall_is_feasible(frame):
    robot, state, prob = _problem(surface=WALL, vx=0.2)
    sol = ConvexMPC(robot, ConvexMPCConfig(frame=frame)).solve(state, prob)
    assert np.all(np.isfinite(sol.forces))
    _feasible(sol.forces, prob, tol=1e-3)


@pytest.mark.parametrize("name", ALL_CONTROLLERS)
def test_the_wall_uses_section_vc_weights_unless_settings_are_given(name):
    wall = gym.make("so3loco/QuadrupedWallSRB-v0", controller=name).unwrapped
    ground = gym.make("so3loco/QuadrupedSRB-v0", controller=name).unwrapped
    assert wall.controller.config.q_p == (20.0, 1.0, 20.0)
    assert ground.controller.config.q_p == (1.0, 1.0, 50.0)
    own = CONTROLLERS[name][1](q_p=(2.0, 2.0, 2.0))
    given = gym.make("so3loco/QuadrupedWallSRB-v0", controller=name, controller_config=own)
    assert given.unwrapped.controller.config.q_p == (2.0, 2.0, 2.0)


def test_pace_defaults_to_the_papers_zero_force_reference():
    pace = gym.make("so3loco/QuadrupedSRB-v0", gait="pace").unwrapped
    trot = gym.make("so3loco/QuadrupedSRB-v0", gait="trot").unwrapped
    assert pace.controller.config.force_reference == "zero"
    assert trot.controller.config.force_reference == "weight"


def _solve_in_worker(queue):
    """In a fresh (forked) worker: BLAS on 2 threads outside, what does a solve see inside?"""
    import so3loco.controller.mpc.nmpc as nmpc_module

    seen = []
    real = nmpc_module.gauss_newton

    def spy(*args, **kwargs):
        seen.append(max(blas_threads().values()))
        return real(*args, **kwargs)

    nmpc_module.gauss_newton = spy
    robot, state, prob = _problem(push_v=0.5)
    with threadpool_limits(limits=2, user_api="blas"):
        NMPC(robot).solve(state, prob)
        queue.put((max(seen), max(blas_threads().values())))


@pytest.mark.forks
def test_vector_env_workers_solve_on_one_blas_thread():
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    proc = ctx.Process(target=_solve_in_worker, args=(queue,))
    proc.start()
    inside, after = queue.get(timeout=60)
    proc.join(timeout=60)
    assert inside == 1 and after == 2


@pytest.mark.parametrize(
    "order", [(0, 1, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0), (1, 0, 2), (0, 2, 1)]
)
def test_every_tait_bryan_order_round_trips(order):
    from so3loco.controller.mpc.euler import EulerChart

    ch = EulerChart("".join("xyz"[i] for i in order), order)
    rng = np.random.default_rng(3)
    theta = rng.uniform(-1.2, 1.2, (40, 3))
    np.testing.assert_allclose(ch.angles(ch.matrix(theta)), theta, rtol=0, atol=1e-10)


def test_the_convex_mpc_solves_one_qp_per_step():
    """The convex MPC's solve is one QP (the NMPC's Gauss-Newton loop is not its to run):
    one iteration, one entry of QP iterations, and its status that QP's."""
    mpc = ConvexMPC(get_robot("quadruped"))
    for state, prob in _recorded(4):
        sol = mpc.solve(state, prob)
        assert sol.iterations == 1
        assert len(sol.qp_iterations) == 1 and sol.qp_iterations[0] >= 1
        assert sol.status == "converged" and not sol.fallback
