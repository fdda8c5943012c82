"""Single-rigid-body model (10)–(11), residual (12) and their analytic Jacobians (21), (31), (32).

State ``x = (R, w, p, v)``: R ∈ SO(3) body-to-world, w body angular velocity, p COM position,
v COM velocity (world). The stored state has 18 numbers; its tangent space has 12, ordered
``δx = (δφ, δw, δp, δv)`` with the retraction ``R = R̄ Exp(δφ)``.

Discrete model (11) with the corrections of NOTES.md, for a horizon of N steps:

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import so3

__all__ = [
    "BodyState",
    "Trajectory",
    "SRBModel",
    "rollout",
    "residual",
    "residual_jacobian",
    "dynamics_jacobians",
]

GRAVITY = np.array([0.0, 0.0, -9.81])


@dataclass(frozen=True)
class BodyState:
    """One state of the rigid body: R ``(3, 3)``, w ``(3,)`` body frame, p ``(3,)``, v ``(3,)``."""

    R: np.ndarray
    w: np.ndarray
    p: np.ndarray
    v: np.ndarray

    def check_finite(self) -> None:
        for name in ("R", "w", "p", "v"):
            value = np.asarray(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(value)):
                raise ValueError(f"state {name} is not finite: {value.tolist()}")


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
        object.__setattr__(self, "inertia_inv", np.linalg.inv(self.inertia))


def _exp_single(x: float, y: float, z: float) -> list[list[float]]:
    """Exp of one small vector as nested floats (the rollout's hot path)."""
    th2 = x * x + y * y + z * z
    if th2 < 1e-8:
        a = 1.0 - th2 / 6.0 + th2 * th2 / 120.0
        b = 0.5 - th2 / 24.0 + th2 * th2 / 720.0
    else:
        th = math.sqrt(th2)
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / th2
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    return [
        [1.0 - b * (yy + zz), b * xy - a * z, b * xz + a * y],
        [b * xy + a * z, 1.0 - b * (xx + zz), b * yz - a * x],
        [b * xz - a * y, b * yz + a * x, 1.0 - b * (xx + yy)],
    ]


def rollout(model: SRBModel, x0: BodyState, F: np.ndarray, r: np.ndarray) -> Trajectory:
    """Roll (11) forward from ``x0`` under forces ``F`` with lever arms ``r``; N = len(F)."""
    n = F.shape[0]
    dt = model.dt
    tau = np.cross(r, F).sum(axis=1)  # (N, 3) world torques
    acc = F.sum(axis=1) / model.mass + model.gravity  # (N, 3)
    v = np.empty((n + 1, 3))
    v[0] = x0.v
    np.cumsum(acc * dt, axis=0, out=v[1:])
    v[1:] += x0.v
    p = np.empty((n + 1, 3))
    p[0] = x0.p
    np.cumsum(v[:-1] * dt + 0.5 * dt * dt * acc, axis=0, out=p[1:])
    p[1:] += x0.p

    inertia = model.inertia
    i_inv = model.inertia_inv
    R = np.empty((n + 1, 3, 3))
    w = np.empty((n + 1, 3))
    R[0] = x0.R
    w[0] = x0.w
    Rk = np.asarray(x0.R, dtype=float)
    wk = np.asarray(x0.w, dtype=float)
    for k in range(n):
        wdot = i_inv @ (Rk.T @ tau[k] - np.cross(wk, inertia @ wk))
        Rk = Rk @ np.array(_exp_single(*(wk * dt)))
        wk = wk + wdot * dt
        R[k + 1] = Rk
        w[k + 1] = wk
    return Trajectory(R, w, p, v)


def residual(
    traj: Trajectory, R_d: np.ndarray, w_d: np.ndarray, p_d: np.ndarray, v_d: np.ndarray
) -> np.ndarray:
    """Residual (12) at steps 1..N, ``(N, 12)``; references indexed like the trajectory.

    h_φ = Log(R_dᵀ R),  h_w = w − Rᵀ w_d,  h_p = p − p_d,  h_v = v − v_d
    """
    R = traj.R[1:]
    h_phi = so3.log(np.swapaxes(R_d[1:], -1, -2) @ R)
    h_w = traj.w[1:] - np.einsum("kji,kj->ki", R, w_d[1:])
    return np.concatenate([h_phi, h_w, traj.p[1:] - p_d[1:], traj.v[1:] - v_d[1:]], axis=1)


def residual_jacobian(traj: Trajectory, h: np.ndarray, w_d: np.ndarray) -> np.ndarray:
    """∂h_k/∂δx_k (21) with the fixes of NOTES.md, ``(N, 12, 12)`` for steps 1..N.

    ∂h_φ/∂δφ = J_r⁻¹(Log(R_dᵀ R̄)),   ∂h_w/∂δφ = −hat(R̄ᵀ w_d),   the rest identity.
    """
    n = h.shape[0]
    jac = np.zeros((n, 12, 12))
    jac[:, 0:3, 0:3] = so3.right_jacobian_inverse(h[:, 0:3])
    c = np.einsum("kji,kj->ki", traj.R[1:], w_d[1:])
    jac[:, 3:6, 0:3] = -so3.hat(c)
    eye = np.eye(3)
    jac[:, 3:6, 3:6] = eye
    jac[:, 6:9, 6:9] = eye
    jac[:, 9:12, 9:12] = eye
    return jac


def dynamics_jacobians(
    model: SRBModel, traj: Trajectory, F: np.ndarray, r: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """∂f_k/∂δx (31) ``(N, 12, 12)`` and ∂f_k/∂δu (32) ``(N, 12, 3 n_legs)``, k = 0..N−1.

    ∂δφ⁺/∂δφ = Exp(w̄Δt)ᵀ            ∂δφ⁺/∂δw = J_r(w̄Δt) Δt
    ∂δw⁺/∂δφ = Δt I⁻¹ hat(R̄ᵀ τ̄)     ∂δw⁺/∂δw = 𝕀 − Δt I⁻¹ (hat(w̄) I − hat(I w̄))
    ∂δp⁺/∂δp = 𝕀, ∂δp⁺/∂δv = Δt 𝕀,  ∂δv⁺/∂δv = 𝕀
    ∂δw⁺/∂δf_i = Δt I⁻¹ R̄ᵀ hat(r_i)  ∂δp⁺/∂δf_i = Δt²/(2m) 𝕀   ∂δv⁺/∂δf_i = Δt/m 𝕀
    """
    n, n_legs, _ = F.shape
    dt = model.dt
    inertia = model.inertia
    i_inv = model.inertia_inv
    R = traj.R[:-1]
    w = traj.w[:-1]
    Rt = np.swapaxes(R, -1, -2)
    tau = np.cross(r, F).sum(axis=1)
    eye = np.eye(3)

    A = np.zeros((n, 12, 12))
    A[:, 0:3, 0:3] = np.swapaxes(so3.exp(w * dt), -1, -2)
    A[:, 0:3, 3:6] = so3.right_jacobian(w * dt) * dt
    A[:, 3:6, 0:3] = dt * i_inv @ so3.hat(np.einsum("kij,kj->ki", Rt, tau))
    A[:, 3:6, 3:6] = eye - dt * i_inv @ (so3.hat(w) @ inertia - so3.hat(w @ inertia.T))
    A[:, 6:9, 6:9] = eye
    A[:, 6:9, 9:12] = dt * eye
    A[:, 9:12, 9:12] = eye

    B = np.zeros((n, 12, 3 * n_legs))
    # (N, n_legs, 3, 3): Δt I⁻¹ R̄ᵀ hat(r_i)
    bw = dt * np.einsum("ab,kbc,kicd->kiad", i_inv, Rt, so3.hat(r))
    B[:, 3:6, :] = bw.transpose(0, 2, 1, 3).reshape(n, 3, 3 * n_legs)
    B[:, 6:9, :] = np.tile(eye * (0.5 * dt * dt / model.mass), n_legs)
    B[:, 9:12, :] = np.tile(eye * (dt / model.mass), n_legs)
    return A, B
