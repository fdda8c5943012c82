"""The convex MPC of Di Carlo, Wensing, Katz, Bledt and Kim (IROS 2018), as published.

The baseline the NMPC on SO(3) is compared with. State and model (their (16)):

    x = (Θ, p, ω, v, 1) ∈ R¹³    Θ Euler angles, ω world angular velocity, v COM velocity

    Θ̇ = R_L(θ_L,k)ᵀ ω                   (small angles about the two other axes)
    ṗ = v
    ω̇ = Î_k⁻¹ Σ_i r_ik × f_i,   Î_k = R_L(θ_L,k) I R_L(θ_L,k)ᵀ   (ω × Iω neglected)
    v̇ = Σ_i f_i / m + g

with R_L the rotation about the chart's large axis (:mod:`so3loco.controller.mpc.euler`: the yaw
ψ for the paper's ZYX chart) taken from the *reference* at step k, and r_ik the same lever
arms the NMPC uses (:class:`~so3loco.controller.problem.MPCProblem`). Continuous to
discrete by the matrix exponential of the augmented matrix ``M = [[A_c, B_c], [0, 0]]``: M³ = 0
(every chain u → ω → Θ, u → v → p, 1 → v → p has two links), so the series ends and

    A_k = I + A_c Δt + A_c² Δt²/2,     B_k = B_c Δt + A_c B_c Δt²/2

is ``expm(M Δt)`` exactly (a test checks it against ``scipy.linalg.expm``).

One QP per step over the stance forces U (condensed, X = Φ x₀ + Γ U):

    min  Σ_{k=1..N} ½ ‖x_k − x_d,k‖²_L + Σ_{k=0..N−1} ½ ‖u_k − u_d‖²_R̃
    s.t. the friction pyramid and normal-force limits (14) of every stance foot, f = 0 in swing (15)

with L = diag(Q̃_φ, Q̃_p, Q̃_w, Q̃_v), R̃ and u_d the NMPC's (same weights, horizon, limits and
QP back-ends, for a fair comparison). The reference angles are the chart's angles of R_d,k,
the large angle unwrapped against the measured one so that a ±π crossing does not spin the
robot back.

The model, its discretisation, the condensing and the prediction are compiled kernels
(:func:`continuous_into`, :func:`discretize_into`, :func:`condense_convex`,
:func:`predict`); the QP goes to DAQP's C solver
from compiled code (:mod:`~.daqp_c`) or, with another back-end object, to that back-end. The
chart's angles and the reference stay in numpy (:mod:`~.euler`).

``frame="world"`` writes the state in world coordinates (the paper). ``frame="surface"``
writes it in the contact surface's frame S (R → SᵀR, p, v, ω, g, r → Sᵀ·): on the wall the
body is then near the chart's origin instead of at its singularity.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..dynamics import GRAVITY, BodyState, Trajectory
from ..problem import MPCProblem
from ..robots import Robot
from . import qp as qpmod
from .base import (
    MPCSettings,
    Solution,
    Workspace,
    checked_state,
    force_reference,
    register_controller,
    shifted_warm_start,
)
from .daqp_c import DAQP_C_API, daqp_settings, daqp_solve
from .euler import get_chart
from .threads import one_blas_thread

__all__ = [
    "ConvexMPCConfig",
    "ConvexMPC",
    "continuous",
    "discretize",
    "continuous_into",
    "discretize_into",
    "condense_convex",
    "predict",
]

FRAMES = ("world", "surface")
_NX = 13  # (Θ, p, ω, v, 1)


@dataclass(frozen=True)
class ConvexMPCConfig(MPCSettings):
    """Settings of the convex MPC: the NMPC's shared :class:`~so3loco.controller.mpc.base.
    MPCSettings` (same weights, horizon, u_d and back-end) and its frame and chart."""

    frame: str = "world"
    """"world" (the paper) or "surface" (the state written in the contact surface's frame)."""
    chart: str = "zyx"
    """Euler chart (:mod:`so3loco.controller.mpc.euler`): "zyx" (the paper), "yxz" (pitch-first)
    or "xyz" (roll-first)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.frame not in FRAMES:
            raise ValueError(f"unknown frame {self.frame!r}; valid frames: {list(FRAMES)}")
        get_chart(self.chart)

    @property
    def l_diag(self) -> np.ndarray:
        """L on (Θ, p, ω, v), ``(12,)``."""
        return np.array(self.q_phi + self.q_p + self.q_w + self.q_v, dtype=float)


@njit(cache=True)
def continuous_into(mass, inertia_inv, large_axis, angle, lever, gravity, Ac, Bc):
    """Their (16) at one step into ``A_c (13, 13)``, ``B_c (13, 3 n)``.

    ``angle``: the large axis' reference angle (R_L turns the inertia,
    ``Î⁻¹ = R_L I⁻¹ R_Lᵀ``); ``lever (n, 3)``: the step's lever arms.
    """
    n_legs = lever.shape[0]
    ii, jj = (1, 2) if large_axis == 0 else ((2, 0) if large_axis == 1 else (0, 1))
    c, s = math.cos(angle), math.sin(angle)
    Rl = np.zeros((3, 3))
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
            Ac[r, 6 + q] = Rl[q, r]  # Θ̇ = R_Lᵀ ω
        Ac[3 + r, 9 + r] = 1.0  # ṗ = v
        Ac[9 + r, 12] = gravity[r]  # v̇ ∋ g
    sk = np.zeros((3, 3))
    for i in range(n_legs):
        rx, ry, rz = lever[i, 0], lever[i, 1], lever[i, 2]
        sk[0, 1], sk[0, 2], sk[1, 0] = -rz, ry, rz
        sk[1, 2], sk[2, 0], sk[2, 1] = -rx, -ry, rx
        tq = Iw @ sk  # ω̇ = Î⁻¹ [r]× f
        for r in range(3):
            for q in range(3):
                Bc[6 + r, 3 * i + q] = tq[r, q]
            Bc[9 + r, 3 * i + r] = 1.0 / mass  # v̇ = f / m


@njit(cache=True)
def discretize_into(Ac, Bc, dt, A_d, B_d):
    """The exact zero-order hold ``expm([[A_c, B_c], [0, 0]] Δt)`` (M³ = 0, module
    docstring): ``A_d = I + A_c Δt + A_c² Δt²/2``, ``B_d = B_c Δt + A_c B_c Δt²/2``."""
    Adt = Ac * dt
    A_d[:, :] = np.eye(Ac.shape[0]) + Adt + 0.5 * (Adt @ Adt)
    B_d[:, :] = Bc * dt + 0.5 * dt * (Adt @ Bc)


@njit(cache=True)
def _continuous(mass, inertia_inv, large_axis, angles, lever, gravity):
    n, n_legs = lever.shape[0], lever.shape[1]
    A_c = np.empty((n, _NX, _NX))
    B_c = np.empty((n, _NX, 3 * n_legs))
    for k in range(n):
        continuous_into(mass, inertia_inv, large_axis, angles[k], lever[k], gravity, A_c[k], B_c[k])
    return A_c, B_c


@njit(cache=True)
def _discretize(A_c, B_c, dt):
    A_d = np.empty_like(A_c)
    B_d = np.empty_like(B_c)
    for k in range(A_c.shape[0]):
        discretize_into(A_c[k], B_c[k], dt, A_d[k], B_d[k])
    return A_d, B_d


@njit(cache=True)
def condense_convex(x0, x_d, A_d, B_d, stance_k, stance_i, l_diag, U_d, r_diag):
    """The condensed QP over the stance forces: ``X = Φ x₀ + Γ U``, then
    ``H = Γᵀ L Γ + R̃`` and ``q = Γᵀ L (Φ x₀ − x_d) − R̃ U_d`` on the 12 tracked states of
    x_1..x_N. Returns ``H (n_u, n_u)`` (symmetric), ``q``, ``G = Γ (12 N, n_u)`` and
    ``err0 = Φ x₀ − x_d (12 N,)``."""
    N = A_d.shape[0]
    n_u = 3 * stance_k.shape[0]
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
    H = G.T @ (G * l_rows.reshape(-1, 1))
    for j in range(n_u):
        H[j, j] += r_diag[j]
    H = np.ascontiguousarray(0.5 * (H + H.T))
    q = G.T @ (l_rows * err0) - r_diag * U_d
    return H, q, G, err0


@njit(cache=True)
def predict(x0, A_d, B_d, F):
    """The discrete model's states ``xs (N+1, 13)`` from ``x0`` under forces ``F (N, n, 3)``
    (in the state's frame)."""
    N = A_d.shape[0]
    xs = np.empty((N + 1, _NX))
    xs[0] = x0
    for k in range(N):
        xs[k + 1] = A_d[k] @ xs[k] + B_d[k] @ np.ascontiguousarray(F[k]).reshape(-1)
    return xs


def continuous(mass, inertia, large_axis, angle, lever, gravity) -> tuple[np.ndarray, np.ndarray]:
    """``A_c (..., 13, 13)``, ``B_c (..., 13, 3 n)`` for angles ``(...)``, levers ``(..., n, 3)``
    (:func:`continuous_into`)."""
    angle = np.asarray(angle, dtype=float)
    lever = np.asarray(lever, dtype=float)
    lead = np.broadcast_shapes(angle.shape, lever.shape[:-2])
    n = lever.shape[-2]
    angles = np.ascontiguousarray(np.broadcast_to(angle, lead).reshape(-1))
    levers = np.ascontiguousarray(np.broadcast_to(lever, lead + (n, 3)).reshape(-1, n, 3))
    inertia_inv = np.linalg.inv(np.asarray(inertia, dtype=float))
    A_c, B_c = _continuous(
        mass, inertia_inv, large_axis, angles, levers, np.asarray(gravity, float)
    )
    return A_c.reshape(lead + (_NX, _NX)), B_c.reshape(lead + (_NX, 3 * n))


def discretize(A_c: np.ndarray, B_c: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`discretize_into` batched over leading dimensions."""
    A_c, B_c = np.asarray(A_c, dtype=float), np.asarray(B_c, dtype=float)
    lead = A_c.shape[:-2]
    A_d, B_d = _discretize(
        np.ascontiguousarray(A_c.reshape((-1,) + A_c.shape[-2:])),
        np.ascontiguousarray(B_c.reshape((-1,) + B_c.shape[-2:])),
        float(dt),
    )
    return A_d.reshape(lead + A_c.shape[-2:]), B_d.reshape(lead + B_c.shape[-2:])


class ConvexMPC:
    """The convex MPC behind the :class:`~so3loco.controller.mpc.base.Controller` protocol.

    Args:
        robot: mass and inertia of the model.
        config: settings (weights, horizon, back-end, frame, chart).
    """

    name = "convex_mpc"

    def __init__(self, robot: Robot, config: ConvexMPCConfig | None = None):
        if config is not None and not isinstance(config, ConvexMPCConfig):
            raise TypeError(f"config must be a ConvexMPCConfig, got {type(config).__name__}")
        self.robot = robot
        self.config = config or ConvexMPCConfig()
        self.chart = get_chart(self.config.chart)
        self._l = self.config.l_diag
        self._r = np.array(self.config.r_force, dtype=float)
        self._inertia_inv = np.linalg.inv(robot.inertia_matrix)
        self.layouts: dict = {}
        """Contact schedule (and limits) -> its layout: built once, kept across episodes."""
        backend = qpmod.make_backend(self.config.backend)
        self.daqp_settings_buffer = (
            daqp_settings(getattr(backend, "_tol", 1e-7)) if DAQP_C_API else None
        )
        """DAQP's settings struct, as its C solver reads it (None without the C API)."""
        self.workspace = Workspace(backend)

    def reset(self) -> None:
        """Clear the workspace (a new episode)."""
        self.workspace.clear()

    @property
    def compiled_qp(self) -> bool:
        """Whether the QP goes to DAQP's C solver from compiled code (the default back-end,
        a DAQP of known layout); otherwise to the back-end object in Python."""
        return DAQP_C_API and isinstance(self.workspace.backend, qpmod.DAQPBackend)

    def solve(self, state: BodyState, problem: MPCProblem) -> Solution:
        """One QP from ``state``; raises ``ValueError`` on non-finite input."""
        with one_blas_thread:
            return self._solve(state, problem)

    def prepare(self, contacts: np.ndarray, limits, surface_frame) -> None:
        """Build the layouts of the schedules ``contacts (S, N, n_legs)`` under ``limits`` in
        the frame ``surface_frame`` before the solves that need them (as
        :meth:`NMPC.prepare <so3loco.controller.mpc.nmpc.NMPC.prepare>`)."""
        S = self._state_frame(np.asarray(surface_frame, dtype=float))
        for contact in np.asarray(contacts, dtype=bool):
            self._layout(contact, limits, S)

    # -- pieces ---------------------------------------------------------------------------
    def _layout(self, contact: np.ndarray, limits, S: np.ndarray) -> tuple:
        """The stance variables and the rows of (14) of a schedule, cached per schedule,
        limits and frame (a gait repeats a few schedules)."""
        key = (contact.tobytes(), contact.shape, limits.key(), S.tobytes())
        cache = self.layouts
        hit = cache.get(key)
        if hit is None:
            stance_k, stance_i = np.nonzero(contact)
            C, lo, hi = limits.stacked_rows(stance_k, stance_i, basis=S)
            hit = (
                stance_k.astype(np.int64),
                stance_i.astype(np.int64),
                np.ascontiguousarray(C),
                lo,
                hi,
                np.tile(self._r, len(stance_k)),
                np.tile(self._l, contact.shape[0]),
                ("convex_mpc",) + key,
            )
            if len(cache) >= 64:
                cache.pop(next(iter(cache)))
            cache[key] = hit
        return hit

    def _frame(self, problem: MPCProblem) -> np.ndarray:
        return self._state_frame(problem.surface_frame)

    def _state_frame(self, surface_frame: np.ndarray) -> np.ndarray:
        """S, the frame the state is written in: the surface's, or the world's."""
        return surface_frame if self.config.frame == "surface" else np.eye(3)

    def _state_vector(self, S: np.ndarray, state: BodyState) -> np.ndarray:
        Rs = S.T @ state.R
        x = np.empty(_NX)
        x[0:3] = self.chart.angles(Rs)
        x[3:6] = S.T @ state.p
        x[6:9] = Rs @ state.w  # world (here: S-frame) angular velocity
        x[9:12] = S.T @ state.v
        x[12] = 1.0
        return x

    def _reference(self, S: np.ndarray, problem: MPCProblem, large_now: float) -> np.ndarray:
        """``x_d (N+1, 12)``; the large angle unwrapped from the measured one."""
        ref = problem.reference
        Rs = S.T @ ref.R
        theta = self.chart.angles(Rs)
        L = self.chart.large_axis
        big = np.unwrap(theta[:, L])
        big += 2 * np.pi * np.round((large_now - big[0]) / (2 * np.pi))
        theta[:, L] = big
        x = np.empty((ref.R.shape[0], 12))
        x[:, 0:3] = theta
        x[:, 3:6] = ref.p @ S
        x[:, 6:9] = ref.w @ S
        x[:, 9:12] = ref.v @ S
        return x

    def _trajectory(self, S: np.ndarray, xs: np.ndarray) -> Trajectory:
        """The model's states ``xs (N+1, 13)`` as a world-frame trajectory."""
        R = S @ self.chart.matrix(xs[:, 0:3])
        w = np.einsum("kji,kj->ki", R, xs[:, 6:9] @ S.T)  # body frame: Rᵀ ω_world
        return Trajectory(R, w, xs[:, 3:6] @ S.T, xs[:, 9:12] @ S.T)

    def _qp(self, H, q, C, lo, hi, key) -> tuple[np.ndarray | None, str, list, float]:
        """``(U or None, status of a failure, QP iterations, QP seconds)``."""
        if self.compiled_qp:
            sense = np.zeros(C.shape[0], np.int32)
            U, flag, iterations = daqp_solve(H, q, C, hi, lo, sense, self.daqp_settings_buffer)
            ok = flag >= 1 and np.all(np.isfinite(U))
            return (U if ok else None), f"daqp exitflag {flag}", [int(iterations)], math.nan
        qp = qpmod.QP(key=key, n=len(q), n_u=len(q), q=q, l=lo, u=hi, P_dense=H, A_dense=C)
        res = self.workspace.backend.solve(qp)
        return res.x, res.status, [res.iterations], res.seconds

    # -- the solve ------------------------------------------------------------------------
    def _solve(self, state: BodyState, problem: MPCProblem) -> Solution:
        t_start = time.perf_counter()
        cfg, robot = self.config, self.robot
        checked_state(state, problem, robot.n_legs, cfg.horizon)
        S = self._frame(problem)
        x0 = self._state_vector(S, state)
        L = self.chart.large_axis
        x_d = self._reference(S, problem, x0[L])
        lever = np.ascontiguousarray(problem.lever @ S)
        contact = problem.contact
        n, n_legs = contact.shape
        stance_k, stance_i, C, lo, hi, r_diag, l_rows, key = self._layout(
            contact, problem.limits, S
        )
        weight = -robot.mass * GRAVITY
        F_d = force_reference(contact, weight, cfg.force_reference) @ S  # in S
        U_d = np.ascontiguousarray(F_d[stance_k, stance_i].reshape(-1))
        A_c, B_c = _continuous(
            robot.mass,
            self._inertia_inv,
            L,
            np.ascontiguousarray(x_d[:n, L]),
            lever,
            S.T @ GRAVITY,
        )
        A_d, B_d = _discretize(A_c, B_c, cfg.dt)
        H, q, G, err0 = condense_convex(x0, x_d, A_d, B_d, stance_k, stance_i, self._l, U_d, r_diag)
        status, fallback, qp_iters, qp_s = "converged", False, [], 0.0
        F = np.zeros((n, n_legs, 3))
        if len(stance_k):
            U, why, qp_iters, qp_s = self._qp(H, q, C, lo, hi, key)
            if U is None:
                status, fallback = f"qp_failed ({why})", True
            else:
                F[stance_k, stance_i] = U.reshape(-1, 3) @ S.T
        if not fallback and not np.all(np.isfinite(F)):
            status, fallback = f"nonfinite_fallback ({status})", True
        if fallback:  # the last plan shifted
            F = shifted_warm_start(self.workspace.last, problem, weight)
        U_s = (F @ S)[stance_k, stance_i].reshape(-1)
        dev = U_s - U_d
        err = err0 + G @ U_s
        cost = 0.5 * float(err @ (l_rows * err)) + 0.5 * float(dev @ (r_diag * dev))
        self.workspace.last = F.copy()
        traj = self._trajectory(S, predict(x0, A_d, B_d, np.ascontiguousarray(F @ S)))
        return Solution(
            u0=F[0].copy(),
            forces=F,
            states=traj,
            iterations=1,
            status=status,
            cost=cost,
            qp_ms=1e3 * qp_s,
            total_ms=1e3 * (time.perf_counter() - t_start),
            fallback=fallback,
            qp_iterations=qp_iters,
            controller=self.name,
        )


register_controller(ConvexMPC.name, ConvexMPC, ConvexMPCConfig)
