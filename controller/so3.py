"""The rotation group SO(3): hat, vee, Exp, Log and the right Jacobians.

Every function accepts a single element or a batch: a vector argument has shape ``(..., 3)``
and a rotation ``(..., 3, 3)``; leading axes broadcast. All maps are exact (closed forms)
away from the singular points and switch to series or to a better-conditioned closed form
near them, so they stay accurate to ~1e-15 at θ → 0 and near θ = π.

    hat(a) b = a × b                                      (a ∈ R³ → so(3))
    Exp(φ)   = I + sin θ / θ · K + (1 − cos θ) / θ² · K²,  K = hat(φ), θ = ‖φ‖  (Rodrigues)
    Log(R)   = θ · axis,  θ = atan2(‖vee(R − Rᵀ)‖ / 2, (tr R − 1) / 2)
    J_r(φ)   = I − (1 − cos θ)/θ² K + (θ − sin θ)/θ³ K²               (16)
    J_r⁻¹(φ) = I + ½ K + (1/θ² − cot(θ/2)/(2θ)) K²                    (17)

The last coefficient is the form of ``(1 + cos θ)/(2θ sin θ)`` that stays finite at θ = π
(see ``shared/paper/NOTES.md``).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "hat",
    "vee",
    "exp",
    "log",
    "right_jacobian",
    "right_jacobian_inverse",
    "exp_and_right_jacobian",
]

_SMALL = 1e-4  # below this θ the series forms are exact to double precision
_NEAR_PI = 3.0  # above this θ, Log reads the axis from the symmetric part of R


def hat(a: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix of ``a``: ``(..., 3) -> (..., 3, 3)``."""
    a = np.asarray(a, dtype=float)
    out = np.zeros(a.shape[:-1] + (3, 3))
    out[..., 0, 1] = -a[..., 2]
    out[..., 0, 2] = a[..., 1]
    out[..., 1, 0] = a[..., 2]
    out[..., 1, 2] = -a[..., 0]
    out[..., 2, 0] = -a[..., 1]
    out[..., 2, 1] = a[..., 0]
    return out


def vee(m: np.ndarray) -> np.ndarray:
    """Inverse of :func:`hat` on the skew part: ``(..., 3, 3) -> (..., 3)``."""
    m = np.asarray(m, dtype=float)
    return 0.5 * np.stack(
        [m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]],
        axis=-1,
    )


def _theta(phi: np.ndarray) -> np.ndarray:
    return np.sqrt(np.sum(phi * phi, axis=-1))


def exp(phi: np.ndarray) -> np.ndarray:
    """Exponential map ``Exp: R³ -> SO(3)``, ``(..., 3) -> (..., 3, 3)``."""
    phi = np.asarray(phi, dtype=float)
    th = _theta(phi)
    th2 = th * th
    small = th < _SMALL
    safe = np.where(small, 1.0, th)
    a = np.where(small, 1.0 - th2 / 6.0 + th2 * th2 / 120.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - th2 / 24.0 + th2 * th2 / 720.0, (1.0 - np.cos(safe)) / (safe * safe))
    k = hat(phi)
    return np.eye(3) + a[..., None, None] * k + b[..., None, None] * (k @ k)


def log(rot: np.ndarray) -> np.ndarray:
    """Logarithm map ``Log: SO(3) -> R³`` with θ ∈ [0, π], ``(..., 3, 3) -> (..., 3)``."""
    rot = np.asarray(rot, dtype=float)
    shape = rot.shape[:-2]
    rot = rot.reshape(-1, 3, 3)
    s = vee(rot)  # = sin θ · axis
    sin_th = _theta(s)
    cos_th = 0.5 * (np.trace(rot, axis1=-2, axis2=-1) - 1.0)
    th = np.arctan2(sin_th, cos_th)
    th2 = th * th
    small = th < _SMALL
    safe_sin = np.where(sin_th > 0.0, sin_th, 1.0)
    scale = np.where(small, 1.0 + th2 / 6.0 + 7.0 * th2 * th2 / 360.0, th / safe_sin)
    out = scale[:, None] * s
    near_pi = np.nonzero(th > _NEAR_PI)[0]
    if near_pi.size:
        r = rot[near_pi]
        c = cos_th[near_pi]
        # (R + Rᵀ)/2 = cos θ I + (1 − cos θ) a aᵀ
        aat = (0.5 * (r + np.swapaxes(r, -1, -2)) - c[:, None, None] * np.eye(3)) / (1.0 - c)[
            :, None, None
        ]
        diag = np.diagonal(aat, axis1=-2, axis2=-1)
        j = np.argmax(diag, axis=-1)
        rows = np.arange(near_pi.size)
        axis = aat[rows, :, j] / np.sqrt(diag[rows, j])[:, None]
        sign = np.where(np.sum(axis * s[near_pi], axis=-1) < 0.0, -1.0, 1.0)
        out[near_pi] = (sign * th[near_pi])[:, None] * axis
    return out.reshape(shape + (3,))


def right_jacobian(phi: np.ndarray) -> np.ndarray:
    """Right Jacobian ``J_r(φ)`` with ``Exp(φ + δ) ≈ Exp(φ) Exp(J_r(φ) δ)``  (16)."""
    phi = np.asarray(phi, dtype=float)
    th = _theta(phi)
    th2 = th * th
    small = th < _SMALL
    safe = np.where(small, 1.0, th)
    a = np.where(small, 0.5 - th2 / 24.0 + th2 * th2 / 720.0, (1.0 - np.cos(safe)) / (safe * safe))
    b = np.where(
        small, 1.0 / 6.0 - th2 / 120.0 + th2 * th2 / 5040.0, (safe - np.sin(safe)) / safe**3
    )
    k = hat(phi)
    return np.eye(3) - a[..., None, None] * k + b[..., None, None] * (k @ k)


def exp_and_right_jacobian(phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(Exp(φ), J_r(φ))`` sharing θ, K and K²: both are ``I + α K + β K²``."""
    phi = np.asarray(phi, dtype=float)
    th = _theta(phi)
    th2 = th * th
    small = th < _SMALL
    safe = np.where(small, 1.0, th)
    sin, cos = np.sin(safe), np.cos(safe)
    a = np.where(small, 1.0 - th2 / 6.0 + th2 * th2 / 120.0, sin / safe)
    b = np.where(small, 0.5 - th2 / 24.0 + th2 * th2 / 720.0, (1.0 - cos) / (safe * safe))
    c = np.where(small, 1.0 / 6.0 - th2 / 120.0 + th2 * th2 / 5040.0, (safe - sin) / safe**3)
    k = hat(phi)
    k2 = k @ k
    eye = np.eye(3)
    a, b, c = a[..., None, None], b[..., None, None], c[..., None, None]
    return eye + a * k + b * k2, eye - b * k + c * k2


def right_jacobian_inverse(phi: np.ndarray) -> np.ndarray:
    """Inverse right Jacobian: ``Log(Exp(φ) Exp(δ)) ≈ φ + J_r⁻¹(φ) δ``  (17), finite at θ = π."""
    phi = np.asarray(phi, dtype=float)
    th = _theta(phi)
    th2 = th * th
    small = th < _SMALL
    safe = np.where(small, 1.0, th)
    c = np.where(
        small,
        1.0 / 12.0 + th2 / 720.0 + th2 * th2 / 30240.0,
        1.0 / (safe * safe) - 1.0 / (2.0 * safe * np.tan(0.5 * safe)),
    )
    k = hat(phi)
    return np.eye(3) + 0.5 * k + c[..., None, None] * (k @ k)
