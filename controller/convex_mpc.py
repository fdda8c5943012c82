"""The convex MPC of Di Carlo, Wensing, Katz, Bledt and Kim (IROS 2018), as published.

The baseline the NMPC on SO(3) is compared with. State and model (their (16)):

    x = (Θ, p, ω, v, 1) ∈ R¹³    Θ Euler angles, ω world angular velocity, v COM velocity

    Θ̇ = R_L(θ_L,k)ᵀ ω                   (small angles about the two other axes)
    ṗ = v
    ω̇ = Î_k⁻¹ Σ_i r_ik × f_i,   Î_k = R_L(θ_L,k) I R_L(θ_L,k)ᵀ   (ω × Iω neglected)
    v̇ = Σ_i f_i / m + g

with R_L the rotation about the chart's large axis (:mod:`so3loco.controller.euler`: the yaw
ψ for the paper's ZYX chart) taken from the *reference* at step k, and r_ik the same lever
arms the NMPC uses (:class:`~so3loco.controller.reference.MPCProblem`). Continuous to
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

``frame="world"`` writes the state in world coordinates (the paper). ``frame="surface"``
writes it in the contact surface's frame S (R → SᵀR, p, v, ω, g, r → Sᵀ·): on the wall the
body is then near the chart's origin instead of at its singularity.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from . import qp as qpmod
from .base import (
    MPCSettings,
    Solution,
    force_reference,
    register_controller,
    shifted_warm_start,
)
from .dynamics import GRAVITY, BodyState, Trajectory
from .euler import axis_rotation, get_chart
from .reference import MPCProblem
from .robots import Robot
from .threads import one_blas_thread

__all__ = ["ConvexMPCConfig", "ConvexMPC", "ConvexMPCWorkspace", "FRAMES", "discretize"]

FRAMES = ("world", "surface")
_NX = 13  # (Θ, p, ω, v, 1)


@dataclass(frozen=True)
class ConvexMPCConfig(MPCSettings):
    """Settings of the convex MPC: the NMPC's shared :class:`~so3loco.controller.base.
    MPCSettings` (same weights, horizon, u_d and back-end) and its frame and chart."""

    frame: str = "world"
    """"world" (the paper) or "surface" (the state written in the contact surface's frame)."""
    chart: str = "zyx"
    """Euler chart (:mod:`so3loco.controller.euler`): "zyx" (the paper) or "yxz" (pitch-first)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.frame not in FRAMES:
            raise ValueError(f"unknown frame {self.frame!r}; valid frames: {list(FRAMES)}")
        get_chart(self.chart)

    @property
    def l_diag(self) -> np.ndarray:
        """L on (Θ, p, ω, v), ``(12,)``."""
        return np.array(self.q_phi + self.q_p + self.q_w + self.q_v, dtype=float)


def continuous(
    mass: float,
    inertia: np.ndarray,
    large_axis: int,
    angle,
    lever: np.ndarray,
    gravity: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """``A_c (..., 13, 13)``, ``B_c (..., 13, 3 n)`` for angles ``(...)``, levers ``(..., n, 3)``.

    ``Î⁻¹ = R_L I⁻¹ R_Lᵀ``: the body inertia's inverse turned, no inverse per step.
    """
    angle = np.asarray(angle, dtype=float)
    lead = angle.shape
    Rl = axis_rotation(large_axis, angle)  # (..., 3, 3)
    I_w_inv = Rl @ np.linalg.inv(inertia) @ np.swapaxes(Rl, -1, -2)
    A = np.zeros(lead + (_NX, _NX))
    A[..., 0:3, 6:9] = np.swapaxes(Rl, -1, -2)
    A[..., 3:6, 9:12] = np.eye(3)
    A[..., 9:12, 12] = gravity
    r = np.asarray(lever, dtype=float)
    n = r.shape[-2]
    skew = np.zeros(r.shape[:-1] + (3, 3))  # (..., n, 3, 3): [r]× per leg
    skew[..., 0, 1], skew[..., 0, 2] = -r[..., 2], r[..., 1]
    skew[..., 1, 0], skew[..., 1, 2] = r[..., 2], -r[..., 0]
    skew[..., 2, 0], skew[..., 2, 1] = -r[..., 1], r[..., 0]
    B = np.zeros(lead + (_NX, 3 * n))
    torque = I_w_inv[..., None, :, :] @ skew  # (..., n, 3, 3)
    B[..., 6:9, :] = np.swapaxes(torque, -3, -2).reshape(lead + (3, 3 * n))
    B[..., 9:12, :] = np.tile(np.eye(3) / mass, n)
    return A, B


def discretize(A_c: np.ndarray, B_c: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation ``expm([[A, B], [0, 0]] Δt)`` (M³ = 0, see above).

    Batched over leading dimensions.
    """
    A_dt = A_c * dt
    A_d = np.eye(A_c.shape[-1]) + A_dt + 0.5 * A_dt @ A_dt
    B_d = B_c * dt + 0.5 * dt * (A_dt @ B_c)
    return A_d, B_d


class ConvexMPCWorkspace:
    """Per-episode data: the last plan (the fallback when a QP fails), the QP's warm start."""

    def __init__(self, backend) -> None:
        self.backend = backend
        self.last: np.ndarray | None = None

    def clear(self) -> None:
        self.last = None
        reset = getattr(self.backend, "reset", None)
        if reset is not None:
            reset()


class ConvexMPC:
    """The convex MPC behind the :class:`~so3loco.controller.base.Controller` protocol.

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
        self.workspace = ConvexMPCWorkspace(qpmod.make_backend(self.config.backend))

    def reset(self) -> None:
        """Clear the workspace (a new episode)."""
        self.workspace.clear()

    def solve(self, state: BodyState, problem: MPCProblem) -> Solution:
        """One QP from ``state``; raises ``ValueError`` on non-finite input."""
        with one_blas_thread:
            return self._solve(state, problem)

    # -- pieces ---------------------------------------------------------------------------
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

    def _predict(self, S, x0, A_d, B_d, F_s) -> Trajectory:
        """The planned trajectory in world coordinates from the discrete model."""
        n = A_d.shape[0]
        xs = np.empty((n + 1, _NX))
        xs[0] = x0
        for k in range(n):
            xs[k + 1] = A_d[k] @ xs[k] + B_d[k] @ F_s[k].reshape(-1)
        return self._trajectory(S, xs)

    def _trajectory(self, S: np.ndarray, xs: np.ndarray) -> Trajectory:
        """The model's states ``xs (N+1, 13)`` as a world-frame trajectory."""
        R = S @ self.chart.matrix(xs[:, 0:3])
        w = np.einsum("kji,kj->ki", R, xs[:, 6:9] @ S.T)  # body frame: Rᵀ ω_world
        return Trajectory(R, w, xs[:, 3:6] @ S.T, xs[:, 9:12] @ S.T)

    def _setup(self, state: BodyState, problem: MPCProblem) -> tuple:
        """The input checked, and what every solve starts from, in the state's frame S:
        ``(S, x0 (13,), x_d (N+1, 12), gravity (3,), lever arms (N, n_legs, 3))``."""
        state.check_finite()
        problem.validate(self.robot.n_legs, self.config.horizon)
        S = self._frame(problem)
        x0 = self._state_vector(S, state)
        x_d = self._reference(S, problem, x0[self.chart.large_axis])
        return S, x0, x_d, S.T @ GRAVITY, problem.lever @ S

    # -- the solve ------------------------------------------------------------------------
    def _solve(self, state: BodyState, problem: MPCProblem) -> Solution:
        t_start = time.perf_counter()
        cfg, robot = self.config, self.robot
        S, x0, x_d, gravity, lever = self._setup(state, problem)
        contact = problem.contact
        n, n_legs = contact.shape
        L = self.chart.large_axis
        A_c, B_c = continuous(robot.mass, robot.inertia_matrix, L, x_d[:n, L], lever, gravity)
        A_d, B_d = discretize(A_c, B_c, cfg.dt)  # (N, 13, 13), (N, 13, 3 n_legs)

        stance_k, stance_i = np.nonzero(contact)
        n_u = 3 * len(stance_k)
        var_k = np.repeat(stance_k, 3)
        var_col = (3 * stance_i[:, None] + np.arange(3)).ravel()
        # X = Φ x0 + Γ U, rows of the 12 tracked states of x_1..x_N
        Phi = np.empty((n, _NX))
        Gam = np.zeros((n, _NX, n_u))
        x_free = x0
        prev = np.zeros((_NX, n_u))
        for k in range(n):
            x_free = A_d[k] @ x_free
            Phi[k] = x_free
            g_k = A_d[k] @ prev
            on = var_k == k
            g_k[:, on] += B_d[k][:, var_col[on]]
            Gam[k] = g_k
            prev = g_k
        G = Gam[:, :12, :].reshape(n * 12, n_u)
        err0 = (Phi[:, :12] - x_d[1:]).reshape(-1)
        l_rows = np.tile(self._l, n)
        weight = -robot.mass * GRAVITY
        F_d = force_reference(contact, weight, cfg.force_reference) @ S  # in S
        U_d = F_d[stance_k, stance_i].reshape(-1)
        r_diag = np.tile(self._r, len(stance_k))
        H = G.T @ (l_rows[:, None] * G)
        H[np.diag_indices(n_u)] += r_diag
        q = G.T @ (l_rows * err0) - r_diag * U_d
        C, lo, hi = problem.limits.stacked_rows(stance_k, stance_i, basis=S)
        key = ("convex_mpc", contact.shape, contact.tobytes(), problem.limits.key(), S.tobytes())

        warm = shifted_warm_start(self.workspace.last, problem, weight)
        status, fallback, qp_ms, qp_iters = "converged", False, 0.0, []
        if n_u == 0:
            F = np.zeros((n, n_legs, 3))
        else:
            qp = qpmod.QP(
                key=key, n=n_u, n_u=n_u, q=q, l=lo, u=hi, P_dense=0.5 * (H + H.T), A_dense=C
            )
            res = self.workspace.backend.solve(qp)
            qp_ms = 1e3 * res.seconds
            qp_iters.append(res.iterations)
            F = np.zeros((n, n_legs, 3))
            if res.ok:
                F[stance_k, stance_i] = res.x.reshape(-1, 3) @ S.T
            else:
                status, fallback, F = f"qp_failed ({res.status})", True, warm
        if not np.all(np.isfinite(F)):
            status, fallback, F = f"nonfinite_fallback ({status})", True, warm
        U_s = (F @ S)[stance_k, stance_i].reshape(-1)
        dev = U_s - U_d
        err = err0 + G @ U_s
        cost = 0.5 * float(err @ (l_rows * err)) + 0.5 * float(dev @ (r_diag * dev))
        self.workspace.last = F.copy()
        traj = self._predict(S, x0, A_d, B_d, F @ S)
        return Solution(
            u0=F[0].copy(),
            forces=F,
            states=traj,
            iterations=1,
            status=status,
            cost=cost,
            qp_ms=qp_ms,
            total_ms=1e3 * (time.perf_counter() - t_start),
            fallback=fallback,
            qp_iterations=qp_iters,
            controller=self.name,
        )


register_controller(ConvexMPC.name, ConvexMPC, ConvexMPCConfig)
