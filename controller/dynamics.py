"""Single-rigid-body model (10)–(11), residual (12) and their analytic Jacobians (21), (31), (32).

State ``x = (R, w, p, v)``: R ∈ SO(3) body-to-world, w body angular velocity, p COM position,
v COM velocity (world). The stored state has 18 numbers; its tangent space has 12, ordered
``δx = (δφ, δw, δp, δv)`` with the retraction ``R = R̄ Exp(δφ)``.

Discrete model (11) with the corrections of docs/paper.md, for a horizon of N steps:

    τ_k   = Σ_i r_ik × f_ik                    (world torque about the COM)
    ẇ_k   = I⁻¹ (R_kᵀ τ_k − w_k × I w_k)        (10d)
    R_k+1 = R_k Exp(w_k Δt)                    (11a)
    w_k+1 = w_k + ẇ_k Δt                       (11b)
    v̇_k   = Σ_i f_ik / m + g
    p_k+1 = p_k + v_k Δt + ½ v̇_k Δt²           (11c)
    v_k+1 = v_k + v̇_k Δt                       (11d)

The lever arms ``r_ik`` (foothold minus planned COM) are parameters of a solve, as in the
paper's Jacobians: the rollout and the Jacobians use the same model.

Shapes: ``F (N, n_legs, 3)`` forces (zero for swing legs), ``r (N, n_legs, 3)``.

Each equation is one compiled kernel: :func:`rollout_into` (11), :func:`residual_into` (12),
:func:`cost` (1), :func:`state_jacobian_into` (31), :func:`force_jacobian_into` (32),
:func:`residual_jacobian_into` (21) and :func:`gauss_newton_weights` (6)–(7); the horizon
kernels (:func:`evaluate`, :func:`linearize_dynamics`, :func:`residual_jacobians`) loop them,
and :func:`rollout`, :func:`residual`, :func:`residual_jacobian` and
:func:`dynamics_jacobians` are their Python faces on :class:`Trajectory` objects.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .so3 import exp_coefficients, hat_entry, log_into, right_jacobian_inverse_into

__all__ = [
    "BodyState",
    "Trajectory",
    "SRBModel",
    "rollout",
    "residual",
    "residual_jacobian",
    "dynamics_jacobians",
    "rollout_into",
    "residual_into",
    "cost",
    "evaluate",
    "state_jacobian_into",
    "force_jacobian_into",
    "residual_jacobian_into",
    "linearize_dynamics",
    "residual_jacobians",
    "gauss_newton_weights",
]

GRAVITY = np.array([0.0, 0.0, -9.81])
ROTATION_TOL = 1e-6
"""How far from orthonormal a state's R may be (max |RᵀR − I|) and still be a rotation."""


@dataclass(frozen=True)
class BodyState:
    """One state of the rigid body: the orientation R ``(3, 3)`` (body to world), the angular
    velocity w ``(3,)`` in the body frame, the COM's position p ``(3,)`` and velocity v
    ``(3,)`` in the world frame (of the whole robot's COM, not the trunk's origin)."""

    R: np.ndarray
    w: np.ndarray
    p: np.ndarray
    v: np.ndarray

    def check_finite(self) -> None:
        """``ValueError`` naming the field unless shapes are right, every entry is finite and
        R is a rotation (orthonormal to 1e-6, det +1)."""
        for name, shape in (("R", (3, 3)), ("w", (3,)), ("p", (3,)), ("v", (3,))):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != shape:
                raise ValueError(f"state {name} has shape {value.shape}, expected {shape}")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"state {name} is not finite: {value.tolist()}")
        R = np.asarray(self.R, dtype=float)
        if np.max(np.abs(R.T @ R - np.eye(3))) > ROTATION_TOL or np.linalg.det(R) < 0:
            raise ValueError(
                f"state R is not a rotation (RᵀR = I and det R = 1 to {ROTATION_TOL}): {R.tolist()}"
            )


@dataclass
class Trajectory:
    """States over a horizon: R ``(N+1, 3, 3)``, w, p, v ``(N+1, 3)``; index 0 is x₀."""

    R: np.ndarray
    w: np.ndarray
    p: np.ndarray
    v: np.ndarray


@dataclass(frozen=True)
class SRBModel:
    """Constants of (11): mass m, body inertia I ``(3, 3)``, step Δt, gravity g."""

    mass: float
    inertia: np.ndarray
    dt: float
    gravity: np.ndarray = field(default_factory=GRAVITY.copy)
    inertia_inv: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        inertia = np.ascontiguousarray(self.inertia, dtype=float)
        object.__setattr__(self, "inertia", inertia)
        object.__setattr__(self, "gravity", np.ascontiguousarray(self.gravity, dtype=float))
        object.__setattr__(self, "inertia_inv", np.linalg.inv(inertia))


# -- the model (11) and the residual (12) -------------------------------------------------------
@njit(cache=True, inline="always")
def rollout_into(R0, w0, p0, v0, F, lever, mass, inertia, inertia_inv, gravity, dt, R, w, p, v):
    """Roll (11) forward from ``x₀`` under ``F (N, L, 3)`` with lever arms ``lever (N, L, 3)``
    into ``R (N+1, 3, 3)``, ``w, p, v (N+1, 3)``."""
    n, n_legs = F.shape[0], F.shape[1]
    R[0] = R0
    w[0] = w0
    p[0] = p0
    v[0] = v0
    E = np.empty((3, 3))
    force = np.empty(3)
    for k in range(n):
        tx = ty = tz = 0.0  # τ_k = Σ r × f (world)
        ax = ay = az = 0.0  # Σ f
        for i in range(n_legs):
            fx, fy, fz = F[k, i, 0], F[k, i, 1], F[k, i, 2]
            rx, ry, rz = lever[k, i, 0], lever[k, i, 1], lever[k, i, 2]
            tx += ry * fz - rz * fy
            ty += rz * fx - rx * fz
            tz += rx * fy - ry * fx
            ax += fx
            ay += fy
            az += fz
        force[0], force[1], force[2] = ax, ay, az
        for j in range(3):  # (11c), (11d)
            acc = force[j] / mass + gravity[j]
            p[k + 1, j] = p[k, j] + v[k, j] * dt + 0.5 * dt * dt * acc
            v[k + 1, j] = v[k, j] + acc * dt
        # ẇ = I⁻¹ (Rᵀτ − w × I w)  (10d)
        bx = R[k, 0, 0] * tx + R[k, 1, 0] * ty + R[k, 2, 0] * tz
        by = R[k, 0, 1] * tx + R[k, 1, 1] * ty + R[k, 2, 1] * tz
        bz = R[k, 0, 2] * tx + R[k, 1, 2] * ty + R[k, 2, 2] * tz
        wx, wy, wz = w[k, 0], w[k, 1], w[k, 2]
        lx = inertia[0, 0] * wx + inertia[0, 1] * wy + inertia[0, 2] * wz
        ly = inertia[1, 0] * wx + inertia[1, 1] * wy + inertia[1, 2] * wz
        lz = inertia[2, 0] * wx + inertia[2, 1] * wy + inertia[2, 2] * wz
        cx = bx - (wy * lz - wz * ly)
        cy = by - (wz * lx - wx * lz)
        cz = bz - (wx * ly - wy * lx)
        # R_k+1 = R_k Exp(w_k Δt)  (11a)
        a, b, _ = exp_coefficients((wx * wx + wy * wy + wz * wz) * (dt * dt))
        x, y, z = wx * dt, wy * dt, wz * dt
        E[0, 0], E[0, 1], E[0, 2] = 1.0 - b * (y * y + z * z), b * x * y - a * z, b * x * z + a * y
        E[1, 0], E[1, 1], E[1, 2] = b * x * y + a * z, 1.0 - b * (x * x + z * z), b * y * z - a * x
        E[2, 0], E[2, 1], E[2, 2] = b * x * z - a * y, b * y * z + a * x, 1.0 - b * (x * x + y * y)
        for row in range(3):
            r0, r1, r2 = R[k, row, 0], R[k, row, 1], R[k, row, 2]
            for col in range(3):
                R[k + 1, row, col] = r0 * E[0, col] + r1 * E[1, col] + r2 * E[2, col]
        # w_k+1 = w_k + ẇ_k Δt  (11b)
        for j in range(3):
            w[k + 1, j] = w[k, j] + dt * (
                inertia_inv[j, 0] * cx + inertia_inv[j, 1] * cy + inertia_inv[j, 2] * cz
            )


@njit(cache=True, inline="always")
def residual_into(R, w, p, v, Rd, wd, pd, vd, h):
    """Residual (12) at steps 1..N into ``h (N, 12)``; references indexed like the states.

    h_φ = Log(R_dᵀ R),  h_w = w − Rᵀ w_d,  h_p = p − p_d,  h_v = v − v_d
    """
    M = np.empty((3, 3))
    phi = np.empty(3)
    for k in range(h.shape[0]):
        s = k + 1
        for a in range(3):
            for b in range(3):
                M[a, b] = (
                    Rd[s, 0, a] * R[s, 0, b] + Rd[s, 1, a] * R[s, 1, b] + Rd[s, 2, a] * R[s, 2, b]
                )
        log_into(M, phi)
        for j in range(3):
            h[k, j] = phi[j]
            h[k, 3 + j] = w[s, j] - (
                R[s, 0, j] * wd[s, 0] + R[s, 1, j] * wd[s, 1] + R[s, 2, j] * wd[s, 2]
            )
            h[k, 6 + j] = p[s, j] - pd[s, j]
            h[k, 9 + j] = v[s, j] - vd[s, j]


@njit(cache=True, inline="always")
def cost(h, q, F, F_d, r_axis):
    """The objective (1): ``Σ_k ½ ‖h_k‖²_Q̃ + Σ_k ½ ‖u_k − u_d‖²_R̃`` with ``q (12,)`` the diagonal
    of Q̃ and ``r_axis (3,)`` R̃ per force axis."""
    total = 0.0
    for k in range(h.shape[0]):
        for j in range(12):
            total += 0.5 * q[j] * h[k, j] * h[k, j]
    for k in range(F.shape[0]):
        for i in range(F.shape[1]):
            for j in range(3):
                d = F[k, i, j] - F_d[k, i, j]
                total += 0.5 * r_axis[j] * d * d
    return total


@njit(cache=True)
def evaluate(
    R0,
    w0,
    p0,
    v0,
    F,
    lever,
    mass,
    inertia,
    inertia_inv,
    gravity,
    dt,
    Rd,
    wd,
    pd,
    vd,
    q,
    F_d,
    r_axis,
):
    """Rollout (11), residual (12) and cost (1) of a force plan ``F (N, L, 3)``.

    Returns ``R (N+1, 3, 3), w, p, v (N+1, 3), h (N, 12), cost``.
    """
    n = F.shape[0]
    R = np.empty((n + 1, 3, 3))
    w = np.empty((n + 1, 3))
    p = np.empty((n + 1, 3))
    v = np.empty((n + 1, 3))
    rollout_into(R0, w0, p0, v0, F, lever, mass, inertia, inertia_inv, gravity, dt, R, w, p, v)
    h = np.empty((n, 12))
    residual_into(R, w, p, v, Rd, wd, pd, vd, h)
    return R, w, p, v, h, cost(h, q, F, F_d, r_axis)


# -- the Jacobians (31), (32), (21) and the Gauss-Newton weights (6)–(7) ----------------------
@njit(cache=True, inline="always")
def state_jacobian_into(R, w, tau, inertia, inertia_inv, dt, A, work):
    """∂f_k/∂δx (31) at ``(R̄, w̄)`` with world torque ``τ̄ (3,)`` into ``A (12, 12)``;
    ``work (4, 3, 3)`` is scratch.

    ∂δφ⁺/∂δφ = Exp(w̄Δt)ᵀ            ∂δφ⁺/∂δw = J_r(w̄Δt) Δt
    ∂δw⁺/∂δφ = Δt I⁻¹ hat(R̄ᵀ τ̄)     ∂δw⁺/∂δw = 𝕀 − Δt I⁻¹ (hat(w̄) I − hat(I w̄))
    ∂δp⁺/∂δp = 𝕀, ∂δp⁺/∂δv = Δt 𝕀,  ∂δv⁺/∂δv = 𝕀
    """
    K, K2, H, T = work[0], work[1], work[2], work[3]
    A[:, :] = 0.0
    x, y, z = w[0] * dt, w[1] * dt, w[2] * dt
    th2 = x * x + y * y + z * z
    a, b, c = exp_coefficients(th2)
    b0 = R[0, 0] * tau[0] + R[1, 0] * tau[1] + R[2, 0] * tau[2]  # R̄ᵀ τ̄
    b1 = R[0, 1] * tau[0] + R[1, 1] * tau[1] + R[2, 1] * tau[2]
    b2 = R[0, 2] * tau[0] + R[1, 2] * tau[1] + R[2, 2] * tau[2]
    l0 = inertia[0, 0] * w[0] + inertia[0, 1] * w[1] + inertia[0, 2] * w[2]  # I w̄
    l1 = inertia[1, 0] * w[0] + inertia[1, 1] * w[1] + inertia[1, 2] * w[2]
    l2 = inertia[2, 0] * w[0] + inertia[2, 1] * w[1] + inertia[2, 2] * w[2]
    for i in range(3):
        for j in range(3):
            K[i, j] = hat_entry(x, y, z, i, j)  # hat(w̄Δt)
            H[i, j] = hat_entry(b0, b1, b2, i, j)  # hat(R̄ᵀ τ̄)
            T[i, j] = -hat_entry(l0, l1, l2, i, j)  # hat(w̄) I − hat(I w̄), below
            K2[i, j] = 0.0
    for i in range(3):
        for j in range(3):
            for m in range(3):
                K2[i, j] += K[i, m] * K[m, j]
                T[i, j] += K[i, m] * inertia[m, j] / dt
    for i in range(3):
        for j in range(3):
            eye = 1.0 if i == j else 0.0
            A[j, i] = eye + a * K[i, j] + b * K2[i, j]  # Exp(w̄Δt)ᵀ
            A[i, 3 + j] = dt * (eye - b * K[i, j] + c * K2[i, j])  # J_r(w̄Δt) Δt
            torque = 0.0
            gyro = 0.0
            for m in range(3):
                torque += inertia_inv[i, m] * H[m, j]
                gyro += inertia_inv[i, m] * T[m, j]
            A[3 + i, j] = dt * torque
            A[3 + i, 3 + j] = eye - dt * gyro
    for j in range(6):
        A[6 + j, 6 + j] = 1.0
    for j in range(3):
        A[6 + j, 9 + j] = dt


@njit(cache=True, inline="always")
def force_jacobian_into(M, r, mass, dt, B):
    """∂f_k/∂δf_i (32) of one leg with lever arm ``r (3,)`` into ``B (12, 3)``, with
    ``M = I⁻¹ R̄ᵀ (3, 3)`` at the step's R̄.

    ∂δw⁺/∂δf_i = Δt I⁻¹ R̄ᵀ hat(r_i)   ∂δp⁺/∂δf_i = Δt²/(2m) 𝕀   ∂δv⁺/∂δf_i = Δt/m 𝕀
    """
    B[:, :] = 0.0
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for m in range(3):
                acc += M[i, m] * hat_entry(r[0], r[1], r[2], m, j)
            B[3 + i, j] = dt * acc
        B[6 + i, i] = 0.5 * dt * dt / mass
        B[9 + i, i] = dt / mass


@njit(cache=True, inline="always")
def residual_jacobian_into(h_phi, R, w_d, Hx):
    """∂h/∂δx (21) with the fixes of docs/paper.md at a state ``R̄`` whose orientation
    residual is ``h_φ (3,)``, into ``Hx (12, 12)``.

    ∂h_φ/∂δφ = J_r⁻¹(h_φ),   ∂h_w/∂δφ = −hat(R̄ᵀ w_d),   the rest identity.
    """
    Hx[:, :] = 0.0
    for j in range(3, 12):
        Hx[j, j] = 1.0
    right_jacobian_inverse_into(h_phi, Hx[0:3, 0:3])
    c0 = R[0, 0] * w_d[0] + R[1, 0] * w_d[1] + R[2, 0] * w_d[2]
    c1 = R[0, 1] * w_d[0] + R[1, 1] * w_d[1] + R[2, 1] * w_d[2]
    c2 = R[0, 2] * w_d[0] + R[1, 2] * w_d[1] + R[2, 2] * w_d[2]
    for i in range(3):
        for j in range(3):
            Hx[3 + i, j] = -hat_entry(c0, c1, c2, i, j)


@njit(cache=True, inline="always")
def linearize_dynamics(R, w, F, lever, inertia, inertia_inv, mass, dt, stance_k, stance_i):
    """(31) and (32) along a rollout: ``A (N, 12, 12)`` at steps 0..N−1 and ``Bu (12, n_u)``,
    the columns of ∂f_k/∂δf_i of the force variables ``(stance_k[f], stance_i[f])``,
    three a pair, in their order."""
    n, n_legs = F.shape[0], F.shape[1]
    A = np.empty((n, 12, 12))
    work = np.empty((4, 3, 3))
    tau = np.empty(3)
    for k in range(n):
        tau[:] = 0.0
        for i in range(n_legs):
            rx, ry, rz = lever[k, i, 0], lever[k, i, 1], lever[k, i, 2]
            fx, fy, fz = F[k, i, 0], F[k, i, 1], F[k, i, 2]
            tau[0] += ry * fz - rz * fy
            tau[1] += rz * fx - rx * fz
            tau[2] += rx * fy - ry * fx
        state_jacobian_into(R[k], w[k], tau, inertia, inertia_inv, dt, A[k], work)
    Bu = np.empty((12, 3 * stance_k.shape[0]))
    B = np.empty((12, 3))
    M = np.empty((3, 3))
    k_of_M = -1
    for f in range(stance_k.shape[0]):
        k = stance_k[f]
        if k != k_of_M:  # I⁻¹ R̄ᵀ, once per step (the variables come step by step)
            for i in range(3):
                for m in range(3):
                    M[i, m] = (
                        inertia_inv[i, 0] * R[k, m, 0]
                        + inertia_inv[i, 1] * R[k, m, 1]
                        + inertia_inv[i, 2] * R[k, m, 2]
                    )
            k_of_M = k
        force_jacobian_into(M, lever[k, stance_i[f]], mass, dt, B)
        Bu[:, 3 * f : 3 * f + 3] = B
    return A, Bu


@njit(cache=True, inline="always")
def residual_jacobians(R, h, wd):
    """(21) at steps 1..N: ``Hx (N, 12, 12)`` from the states ``R (N+1, 3, 3)``, the residuals
    ``h (N, 12)`` and ``w_d (N+1, 3)``."""
    n = h.shape[0]
    Hx = np.empty((n, 12, 12))
    for k in range(n):
        residual_jacobian_into(h[k, 0:3], R[k + 1], wd[k + 1], Hx[k])
    return Hx


@njit(cache=True, inline="always")
def gauss_newton_weights(Hx, h, q):
    """``Q''_k = Hxᵀ Q̃ Hx`` and ``Q'_k h_k = Hxᵀ Q̃ h_k`` (6)–(7): ``(N, 12, 12)``, ``(N, 12)``.

    Hx is 𝕀 but for its (φ, φ) and (w, φ) blocks (21), so only the leading 6×6 block of
    Q'' is not diagonal.
    """
    n = h.shape[0]
    Qpp = np.zeros((n, 12, 12))
    qy = np.zeros((n, 12))
    for k in range(n):
        for a in range(6):
            for b in range(6):
                acc = 0.0
                for j in range(6):
                    acc += Hx[k, j, a] * q[j] * Hx[k, j, b]
                Qpp[k, a, b] = acc
            acc = 0.0
            for j in range(6):
                acc += Hx[k, j, a] * q[j] * h[k, j]
            qy[k, a] = acc
        for a in range(6, 12):
            Qpp[k, a, a] = q[a]
            qy[k, a] = q[a] * h[k, a]
    return Qpp, qy


# -- Python faces ------------------------------------------------------------------------------
def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


def rollout(model: SRBModel, x0: BodyState, F: np.ndarray, r: np.ndarray) -> Trajectory:
    """Roll (11) forward from ``x0`` under forces ``F`` with lever arms ``r``; N = len(F)."""
    n = F.shape[0]
    traj = Trajectory(np.empty((n + 1, 3, 3)), *(np.empty((n + 1, 3)) for _ in range(3)))
    rollout_into(
        _f64(x0.R),
        _f64(x0.w),
        _f64(x0.p),
        _f64(x0.v),
        _f64(F),
        _f64(r),
        model.mass,
        model.inertia,
        model.inertia_inv,
        model.gravity,
        model.dt,
        traj.R,
        traj.w,
        traj.p,
        traj.v,
    )
    return traj


def residual(
    traj: Trajectory, R_d: np.ndarray, w_d: np.ndarray, p_d: np.ndarray, v_d: np.ndarray
) -> np.ndarray:
    """Residual (12) at steps 1..N, ``(N, 12)`` (:func:`residual_into`)."""
    h = np.empty((traj.R.shape[0] - 1, 12))
    residual_into(*(_f64(a) for a in (traj.R, traj.w, traj.p, traj.v, R_d, w_d, p_d, v_d)), h)
    return h


def residual_jacobian(traj: Trajectory, h: np.ndarray, w_d: np.ndarray) -> np.ndarray:
    """∂h_k/∂δx_k (21), ``(N, 12, 12)`` for steps 1..N (:func:`residual_jacobian_into`)."""
    return residual_jacobians(_f64(traj.R), _f64(h), _f64(w_d))


def dynamics_jacobians(
    model: SRBModel, traj: Trajectory, F: np.ndarray, r: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """∂f_k/∂δx (31) ``(N, 12, 12)`` and ∂f_k/∂δu (32) ``(N, 12, 3 n_legs)``, k = 0..N−1."""
    n, n_legs, _ = F.shape
    k, i = np.divmod(np.arange(n * n_legs), n_legs)
    A, Bu = linearize_dynamics(
        _f64(traj.R),
        _f64(traj.w),
        _f64(F),
        _f64(r),
        model.inertia,
        model.inertia_inv,
        model.mass,
        model.dt,
        k,
        i,
    )
    return A, Bu.reshape(12, n, 3 * n_legs).transpose(1, 0, 2)
