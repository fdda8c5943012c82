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
ROTATION_TOL = 1e-6
"""How far from orthonormal a state's R may be (max |RᵀR − I|) and still be a rotation."""


@dataclass(frozen=True)
class BodyState:
    """One state of the rigid body: R ``(3, 3)``, w ``(3,)`` body frame, p ``(3,)``, v ``(3,)``."""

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
        object.__setattr__(self, "inertia_inv", np.linalg.inv(self.inertia))


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` over the last axis (broadcasting); cheaper than ``np.cross`` on small arrays."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _rotation_rollout(R0, w0, tau, inertia, inertia_inv, dt):
    """(11a), (11b) for all steps with plain floats: the loop is sequential and tiny."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R0.tolist()
    wx, wy, wz = w0.tolist()
    (i00, i01, i02), (i10, i11, i12), (i20, i21, i22) = inertia.tolist()
    (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = inertia_inv.tolist()
    Rs = [[r00, r01, r02, r10, r11, r12, r20, r21, r22]]
    ws = [[wx, wy, wz]]
    for tx, ty, tz in tau.tolist():
        # body-frame torque Rᵀ τ and gyroscopic term w × I w
        bx = r00 * tx + r10 * ty + r20 * tz
        by = r01 * tx + r11 * ty + r21 * tz
        bz = r02 * tx + r12 * ty + r22 * tz
        lx = i00 * wx + i01 * wy + i02 * wz
        ly = i10 * wx + i11 * wy + i12 * wz
        lz = i20 * wx + i21 * wy + i22 * wz
        cx = bx - (wy * lz - wz * ly)
        cy = by - (wz * lx - wx * lz)
        cz = bz - (wx * ly - wy * lx)
        # Exp(w Δt) by Rodrigues, series below 1e-4 rad
        x, y, z = wx * dt, wy * dt, wz * dt
        th2 = x * x + y * y + z * z
        if th2 < 1e-8:
            a = 1.0 - th2 / 6.0 + th2 * th2 / 120.0
            b = 0.5 - th2 / 24.0 + th2 * th2 / 720.0
        elif not math.isfinite(th2):  # a rate that overflowed: NaN, which the solve catches
            a = b = math.nan
        else:
            th = math.sqrt(th2)
            a = math.sin(th) / th
            b = (1.0 - math.cos(th)) / th2
        xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
        e00, e01, e02 = 1.0 - b * (yy + zz), b * xy - a * z, b * xz + a * y
        e10, e11, e12 = b * xy + a * z, 1.0 - b * (xx + zz), b * yz - a * x
        e20, e21, e22 = b * xz - a * y, b * yz + a * x, 1.0 - b * (xx + yy)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = (
            r00 * e00 + r01 * e10 + r02 * e20,
            r00 * e01 + r01 * e11 + r02 * e21,
            r00 * e02 + r01 * e12 + r02 * e22,
            r10 * e00 + r11 * e10 + r12 * e20,
            r10 * e01 + r11 * e11 + r12 * e21,
            r10 * e02 + r11 * e12 + r12 * e22,
            r20 * e00 + r21 * e10 + r22 * e20,
            r20 * e01 + r21 * e11 + r22 * e21,
            r20 * e02 + r21 * e12 + r22 * e22,
        )
        wx, wy, wz = (
            wx + dt * (j00 * cx + j01 * cy + j02 * cz),
            wy + dt * (j10 * cx + j11 * cy + j12 * cz),
            wz + dt * (j20 * cx + j21 * cy + j22 * cz),
        )
        Rs.append([r00, r01, r02, r10, r11, r12, r20, r21, r22])
        ws.append([wx, wy, wz])
    return np.array(Rs).reshape(-1, 3, 3), np.array(ws)


def rollout(model: SRBModel, x0: BodyState, F: np.ndarray, r: np.ndarray) -> Trajectory:
    """Roll (11) forward from ``x0`` under forces ``F`` with lever arms ``r``; N = len(F)."""
    n = F.shape[0]
    dt = model.dt
    tau = cross(r, F).sum(axis=1)  # (N, 3) world torques
    acc = F.sum(axis=1) * (1.0 / model.mass) + model.gravity  # (N, 3)
    v = np.empty((n + 1, 3))
    v[0] = x0.v
    np.cumsum(acc * dt, axis=0, out=v[1:])
    v[1:] += x0.v
    p = np.empty((n + 1, 3))
    p[0] = x0.p
    np.cumsum(v[:-1] * dt + 0.5 * dt * dt * acc, axis=0, out=p[1:])
    p[1:] += x0.p
    R, w = _rotation_rollout(
        np.asarray(x0.R, dtype=float),
        np.asarray(x0.w, dtype=float),
        tau,
        model.inertia,
        model.inertia_inv,
        dt,
    )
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


_TEMPLATES: dict = {}


def _template(key, make):
    arr = _TEMPLATES.get(key)
    if arr is None:
        arr = _TEMPLATES[key] = make()
    return arr.copy()


def _h_template(n: int) -> np.ndarray:
    jac = np.zeros((n, 12, 12))
    jac[:, 3:12, 3:12] = np.eye(9)
    return jac


def residual_jacobian(traj: Trajectory, h: np.ndarray, w_d: np.ndarray) -> np.ndarray:
    """∂h_k/∂δx_k (21) with the fixes of NOTES.md, ``(N, 12, 12)`` for steps 1..N.

    ∂h_φ/∂δφ = J_r⁻¹(Log(R_dᵀ R̄)),   ∂h_w/∂δφ = −hat(R̄ᵀ w_d),   the rest identity.
    """
    n = h.shape[0]
    jac = _template(("h", n), lambda: _h_template(n))
    jac[:, 0:3, 0:3] = so3.right_jacobian_inverse(h[:, 0:3])
    c = np.einsum("kji,kj->ki", traj.R[1:], w_d[1:])
    jac[:, 3:6, 0:3] = -so3.hat(c)
    return jac


def _a_template(n: int, dt: float) -> np.ndarray:
    A = np.zeros((n, 12, 12))
    A[:, 6:12, 6:12] = np.eye(6)
    A[:, 6:9, 9:12] = dt * np.eye(3)
    return A


def _b_template(n: int, n_legs: int, dt: float, mass: float) -> np.ndarray:
    B = np.zeros((n, 12, 3 * n_legs))
    B[:, 6:9, :] = np.tile(np.eye(3) * (0.5 * dt * dt / mass), n_legs)
    B[:, 9:12, :] = np.tile(np.eye(3) * (dt / mass), n_legs)
    return B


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
    tau = cross(r, F).sum(axis=1)

    A = _template(("A", n, dt), lambda: _a_template(n, dt))
    E, Jr = so3.exp_and_right_jacobian(w * dt)
    A[:, 0:3, 0:3] = np.swapaxes(E, -1, -2)
    A[:, 0:3, 3:6] = Jr * dt
    M = dt * (i_inv @ Rt)  # (N, 3, 3) Δt I⁻¹ R̄ᵀ
    A[:, 3:6, 0:3] = dt * (i_inv @ so3.hat(np.einsum("kij,kj->ki", Rt, tau)))
    A[:, 3:6, 3:6] = np.eye(3) - dt * (i_inv @ (so3.hat(w) @ inertia - so3.hat(w @ inertia.T)))

    B = _template(("B", n, n_legs, dt, model.mass), lambda: _b_template(n, n_legs, dt, model.mass))
    bw = M[:, None] @ so3.hat(r)  # (N, n_legs, 3, 3)
    B[:, 3:6, :] = bw.transpose(0, 2, 1, 3).reshape(n, 3, 3 * n_legs)
    return A, B
