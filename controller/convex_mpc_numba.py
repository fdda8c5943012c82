"""The convex MPC of :mod:`so3loco.controller.convex_mpc` with its model, condensing and QP
compiled by numba.

Same model, same QP, same fallback; what changes is who does the arithmetic. One compiled
call builds, for every step k, ``A_c``, ``B_c`` (their (16), the inertia turned by the
reference's large angle), the exact zero-order hold ``A_k = I + A_c Δt + A_c² Δt²/2``,
``B_k = B_c Δt + A_c B_c Δt²/2``, the condensed prediction ``X = Φ x₀ + Γ U`` over the stance
forces, ``H = Γᵀ L Γ + R̃`` and ``q = Γᵀ L (Φ x₀ − x_d) − R̃ U_d``, and solves the QP with
DAQP's C ``daqp_quadprog`` from inside (as :class:`~so3loco.controller.nmpc_numba.NumbaNMPC`
does; cold-started, where the numpy convex MPC warm-starts DAQP's duals: the QP's solution
is the same). The chart's angles, the reference and the predicted trajectory stay in numpy.
With another back-end (OSQP, a test's object) or a DAQP whose C layout is not known, it
solves as the numpy convex MPC does.

The numpy :class:`~so3loco.controller.convex_mpc.ConvexMPC` stays the readable reference;
``tests/test_convex_mpc_numba.py`` holds this one to it (forces to 1e-6 N, the same status)
on recorded closed-loop problems of the ground, the wall, the turn and the flip.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from . import qp as qpmod
from .base import Solution, force_reference, register_controller, shifted_warm_start
from .convex_mpc import _NX, ConvexMPC, ConvexMPCConfig
from .dynamics import GRAVITY, BodyState
from .daqp_c import DAQP_C_API, daqp_settings, daqp_solve
from .reference import MPCProblem
from .threads import one_blas_thread

__all__ = ["NumbaConvexMPC"]


@njit(cache=True)
def _condense_and_solve(
    x0, x_d, angles, large_axis, lever, mass, inertia_inv, gravity, dt, l_diag, stance_k,
    stance_i, U_d, r_diag, C, lo, hi, settings,
):  # fmt: skip
    """The condensed QP of the convex MPC and its DAQP solution (module docstring).

    Returns ``(U (n_u,), exitflag, iterations, err0 (12 N,), G (12 N, n_u), A_d, B_d, xs)``
    with ``xs (N+1, 13)`` the states the discrete model predicts under U.
    """
    N = x_d.shape[0] - 1
    n_legs = lever.shape[1]
    n_u = 3 * stance_k.shape[0]
    A_d = np.zeros((N, _NX, _NX))
    B_d = np.zeros((N, _NX, 3 * n_legs))
    Rl = np.zeros((3, 3))
    Ac = np.zeros((_NX, _NX))
    Bc = np.zeros((_NX, 3 * n_legs))
    ii, jj = (1, 2) if large_axis == 0 else ((2, 0) if large_axis == 1 else (0, 1))
    for k in range(N):
        c, s = math.cos(angles[k]), math.sin(angles[k])
        Rl[:, :] = 0.0
        Rl[large_axis, large_axis] = 1.0
        Rl[ii, ii] = c
        Rl[jj, jj] = c
        Rl[ii, jj] = -s
        Rl[jj, ii] = s
        Iw = Rl @ inertia_inv @ Rl.T
        Ac[:, :] = 0.0
        Bc[:, :] = 0.0
        for r in range(3):
            for q in range(3):
                Ac[r, 6 + q] = Rl[q, r]
            Ac[3 + r, 9 + r] = 1.0
            Ac[9 + r, 12] = gravity[r]
        for i in range(n_legs):
            rx, ry, rz = lever[k, i, 0], lever[k, i, 1], lever[k, i, 2]
            sk = np.array([[0.0, -rz, ry], [rz, 0.0, -rx], [-ry, rx, 0.0]])
            tq = Iw @ sk
            for r in range(3):
                for q in range(3):
                    Bc[6 + r, 3 * i + q] = tq[r, q]
                Bc[9 + r, 3 * i + r] = 1.0 / mass
        Adt = Ac * dt
        A_d[k] = np.eye(_NX) + Adt + 0.5 * (Adt @ Adt)
        B_d[k] = Bc * dt + 0.5 * dt * (Adt @ Bc)
    # X = Φ x₀ + Γ U (rows of the 12 tracked states of x_1..x_N)
    G = np.zeros((12 * N, n_u))
    err0 = np.zeros(12 * N)
    x_free = x0.copy()
    prev = np.zeros((_NX, n_u))
    for k in range(N):
        x_free = A_d[k] @ x_free
        g_k = A_d[k] @ prev
        for j in range(stance_k.shape[0]):
            if stance_k[j] == k:
                for q in range(3):
                    g_k[:, 3 * j + q] += B_d[k][:, 3 * stance_i[j] + q]
        for r in range(12):
            err0[12 * k + r] = x_free[r] - x_d[k + 1, r]
            G[12 * k + r] = g_k[r]
        prev = g_k
    l_rows = np.empty(12 * N)
    for k in range(N):
        l_rows[12 * k : 12 * k + 12] = l_diag
    LG = G * l_rows.reshape(-1, 1)
    H = G.T @ LG
    for j in range(n_u):
        H[j, j] += r_diag[j]
    H = 0.5 * (H + H.T)
    q = G.T @ (l_rows * err0) - r_diag * U_d
    if n_u == 0:
        U, exitflag, iterations = np.zeros(0), 1, 0
    else:
        sense = np.zeros(C.shape[0], np.int32)
        U, exitflag, iterations = daqp_solve(
            np.ascontiguousarray(H), q, np.ascontiguousarray(C), hi, lo, sense, settings
        )
    xs = np.empty((N + 1, _NX))
    xs[0] = x0
    u_k = np.zeros(3 * n_legs)
    for k in range(N):
        u_k[:] = 0.0
        for j in range(stance_k.shape[0]):
            if stance_k[j] == k:
                for q3 in range(3):
                    u_k[3 * stance_i[j] + q3] = U[3 * j + q3]
        xs[k + 1] = A_d[k] @ xs[k] + B_d[k] @ u_k
    return U, exitflag, iterations, err0, G, A_d, B_d, xs


class NumbaConvexMPC(ConvexMPC):
    """:class:`~so3loco.controller.convex_mpc.ConvexMPC` with the compiled model, condensing
    and QP (module docstring); registered as ``"convex_mpc_numba"``."""

    name = "convex_mpc_numba"

    def __init__(self, robot, config: ConvexMPCConfig | None = None):
        super().__init__(robot, config)
        self._layouts: dict = {}
        self._inertia_inv = np.linalg.inv(robot.inertia_matrix)
        tol = getattr(self.workspace.backend, "_tol", 1e-7)
        self._daqp_settings = daqp_settings(tol) if DAQP_C_API else None

    def solve(self, state: BodyState, problem: MPCProblem) -> Solution:
        with one_blas_thread:
            if DAQP_C_API and isinstance(self.workspace.backend, qpmod.DAQPBackend):
                return self._solve_compiled(state, problem)
            return super()._solve(state, problem)

    def prepare(self, contacts: np.ndarray, limits, surface_frame) -> None:
        """Build the layouts of the schedules ``contacts (S, N, n_legs)`` under ``limits`` in
        the frame ``surface_frame`` before the solves that need them (as
        :meth:`NMPC.prepare <so3loco.controller.nmpc.NMPC.prepare>`)."""
        S = self._state_frame(np.asarray(surface_frame, dtype=float))
        for contact in np.asarray(contacts, dtype=bool):
            self._layout(contact, limits, S)

    def _layout(self, contact: np.ndarray, limits, S: np.ndarray) -> tuple:
        """The stance variables and the rows of (14) of a schedule, cached per schedule,
        limits and frame (a gait repeats a few schedules)."""
        key = (contact.tobytes(), contact.shape, limits.key(), S.tobytes())
        cache = self._layouts
        hit = cache.get(key)
        if hit is None:
            stance_k, stance_i = np.nonzero(contact)
            C, lo, hi = limits.stacked_rows(stance_k, stance_i, basis=S)
            hit = (
                stance_k.astype(np.int64), stance_i.astype(np.int64), np.ascontiguousarray(C),
                lo, hi, np.tile(self._r, len(stance_k)), np.tile(self._l, contact.shape[0]),
            )  # fmt: skip
            if len(cache) >= 64:
                cache.pop(next(iter(cache)))
            cache[key] = hit
        return hit

    def _solve_compiled(self, state: BodyState, problem: MPCProblem) -> Solution:
        t_start = time.perf_counter()
        cfg, robot = self.config, self.robot
        S, x0, x_d, gravity, lever = self._setup(state, problem)
        lever = np.ascontiguousarray(lever)
        contact = problem.contact
        n, n_legs = contact.shape
        L = self.chart.large_axis
        stance_k, stance_i, C, lo, hi, r_diag, l_rows = self._layout(contact, problem.limits, S)
        weight = -robot.mass * GRAVITY
        F_d = force_reference(contact, weight, cfg.force_reference) @ S
        U_d = np.ascontiguousarray(F_d[stance_k, stance_i].reshape(-1))
        status, fallback = "converged", False
        F = np.zeros((n, n_legs, 3))
        U, exitflag, iterations, err0, G, A_d, B_d, xs = _condense_and_solve(
            x0, np.ascontiguousarray(x_d), np.ascontiguousarray(x_d[:n, L]), L, lever,
            robot.mass, self._inertia_inv, gravity, cfg.dt, self._l, stance_k, stance_i, U_d,
            r_diag, C, lo, hi, self._daqp_settings,
        )  # fmt: skip
        qp_iters = [int(iterations)] if len(stance_k) else []
        if len(stance_k) and not (exitflag >= 1 and np.all(np.isfinite(U))):
            status, fallback = f"qp_failed (daqp exitflag {exitflag})", True
        elif len(stance_k):
            F[stance_k, stance_i] = U.reshape(-1, 3) @ S.T
        if not fallback and not np.all(np.isfinite(F)):
            status, fallback = f"nonfinite_fallback ({status})", True
        if fallback:  # the last plan shifted, as the numpy convex MPC falls back
            F = shifted_warm_start(self.workspace.last, problem, weight)
        U_s = (F @ S)[stance_k, stance_i].reshape(-1)
        dev = U_s - U_d
        err = err0 + G @ U_s
        cost = 0.5 * float(err @ (l_rows * err)) + 0.5 * float(dev @ (r_diag * dev))
        self.workspace.last = F.copy()
        if fallback:
            traj = self._predict(S, x0, A_d, B_d, F @ S)
        else:
            traj = self._trajectory(S, xs)
        return Solution(
            u0=F[0].copy(),
            forces=F,
            states=traj,
            iterations=1,
            status=status,
            cost=cost,
            qp_ms=float("nan"),  # inside the compiled call, not timed separately
            total_ms=1e3 * (time.perf_counter() - t_start),
            fallback=fallback,
            qp_iterations=qp_iters,
            controller=self.name,
        )


register_controller(NumbaConvexMPC.name, NumbaConvexMPC, ConvexMPCConfig)
