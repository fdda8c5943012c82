"""The rotation group SO(3): hat, vee, Exp, Log and the right Jacobians, each written once.

Each map is a compiled kernel on one element (``*_into``, writing into ``out``), which the
controllers' kernels call, and a Python function on a batch, which loops the same kernel: a
vector argument has shape ``(..., 3)`` and a rotation ``(..., 3, 3)``. Under
``NUMBA_DISABLE_JIT=1`` the kernels run as the Python they are written in. All maps are
exact (closed forms) away from the singular points and switch to series or to a
better-conditioned closed form near them, so they stay accurate to ~1e-15 at θ → 0 and near
θ = π.

    hat(a) b = a × b                                      (a ∈ R³ → so(3))
    Exp(φ)   = I + sin θ / θ · K + (1 − cos θ) / θ² · K²,  K = hat(φ), θ = ‖φ‖  (Rodrigues)
    Log(R)   = θ · axis,  θ = atan2(‖vee(R − Rᵀ)‖ / 2, (tr R − 1) / 2)
    J_r(φ)   = I − (1 − cos θ)/θ² K + (θ − sin θ)/θ³ K²               (16)
    J_r⁻¹(φ) = I + ½ K + (1/θ² − cot(θ/2)/(2θ)) K²                    (17)

The last coefficient is the form of ``(1 + cos θ)/(2θ sin θ)`` that stays finite at θ = π
(see ``docs/paper.md``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "hat",
    "vee",
    "exp",
    "log",
    "right_jacobian",
    "right_jacobian_inverse",
    "exp_and_right_jacobian",
    "exp_coefficients",
    "right_jacobian_inverse_coefficient",
    "hat_entry",
    "hat_into",
    "exp_into",
    "log_into",
    "right_jacobian_inverse_into",
]

SMALL = 1e-4
"""Below this θ the series forms are exact to double precision."""
NEAR_PI = 3.0
"""Above this θ, Log reads the axis from the symmetric part of R."""


# -- one element ----------------------------------------------------------------------------
@njit(cache=True, inline="always")
def exp_coefficients(th2):
    """``(a, b, c)`` with ``Exp(φ) = I + a K + b K²`` and ``J_r(φ) = I − b K + c K²``:
    ``a = sin θ/θ``, ``b = (1 − cos θ)/θ²``, ``c = (θ − sin θ)/θ³`` at ``θ² = th2``, by their
    series below :data:`SMALL`; NaN for a non-finite θ."""
    if th2 < SMALL * SMALL:
        a = 1.0 - th2 / 6.0 + th2 * th2 / 120.0
        b = 0.5 - th2 / 24.0 + th2 * th2 / 720.0
        c = 1.0 / 6.0 - th2 / 120.0 + th2 * th2 / 5040.0
        return a, b, c
    if not math.isfinite(th2):
        return math.nan, math.nan, math.nan
    th = math.sqrt(th2)
    sin = math.sin(th)
    return sin / th, (1.0 - math.cos(th)) / th2, (th - sin) / (th2 * th)


@njit(cache=True, inline="always")
def right_jacobian_inverse_coefficient(th2):
    """``c`` with ``J_r⁻¹(φ) = I + ½ K + c K²`` (17): ``1/θ² − cot(θ/2)/(2θ)``, by its series
    below :data:`SMALL`; finite at θ = π."""
    if th2 < SMALL * SMALL:
        return 1.0 / 12.0 + th2 / 720.0 + th2 * th2 / 30240.0
    th = math.sqrt(th2)
    return 1.0 / th2 - 1.0 / (2.0 * th * math.tan(0.5 * th))


@njit(cache=True, inline="always")
def hat_entry(a0, a1, a2, i, j):
    """``hat(a)[i, j]`` of ``a = (a0, a1, a2)``: ``hat(a) b = a × b``."""
    if i == j:
        return 0.0
    if i == 0:
        return -a2 if j == 1 else a1
    if i == 1:
        return a2 if j == 0 else -a0
    return -a1 if j == 0 else a0


@njit(cache=True)
def hat_into(a, out):
    """``out (3, 3) = hat(a)`` for ``a (3,)``."""
    for i in range(3):
        for j in range(3):
            out[i, j] = hat_entry(a[0], a[1], a[2], i, j)


@njit(cache=True, inline="always")
def _quadratic_into(a, alpha, beta, out):
    """``out = I + α hat(a) + β hat(a)²`` (every map above but Log has this form)."""
    x, y, z = a[0], a[1], a[2]
    out[0, 0] = 1.0 - beta * (y * y + z * z)
    out[0, 1] = beta * x * y - alpha * z
    out[0, 2] = beta * x * z + alpha * y
    out[1, 0] = beta * x * y + alpha * z
    out[1, 1] = 1.0 - beta * (x * x + z * z)
    out[1, 2] = beta * y * z - alpha * x
    out[2, 0] = beta * x * z - alpha * y
    out[2, 1] = beta * y * z + alpha * x
    out[2, 2] = 1.0 - beta * (x * x + y * y)


@njit(cache=True, inline="always")
def exp_into(phi, out):
    """``out (3, 3) = Exp(φ)`` (Rodrigues)."""
    a, b, _ = exp_coefficients(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    _quadratic_into(phi, a, b, out)


@njit(cache=True, inline="always")
def right_jacobian_into(phi, out):
    """``out (3, 3) = J_r(φ)`` (16)."""
    _, b, c = exp_coefficients(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    _quadratic_into(phi, -b, c, out)


@njit(cache=True, inline="always")
def right_jacobian_inverse_into(phi, out):
    """``out (3, 3) = J_r⁻¹(φ)`` (17)."""
    c = right_jacobian_inverse_coefficient(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    _quadratic_into(phi, 0.5, c, out)


@njit(cache=True, inline="always")
def log_into(R, out):
    """``out (3,) = Log(R)`` with θ ∈ [0, π].

    Away from π: ``θ / sin θ · vee(R)`` (series of θ / sin θ below :data:`SMALL`). Above
    :data:`NEAR_PI` the axis comes from ``(R + Rᵀ)/2 = cos θ I + (1 − cos θ) a aᵀ``: the column
    of ``a aᵀ`` with the largest diagonal, signed to agree with ``vee(R) = sin θ · a``.
    """
    sx = 0.5 * (R[2, 1] - R[1, 2])
    sy = 0.5 * (R[0, 2] - R[2, 0])
    sz = 0.5 * (R[1, 0] - R[0, 1])
    sin_th = math.sqrt(sx * sx + sy * sy + sz * sz)
    cos_th = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    th = math.atan2(sin_th, cos_th)
    if th > NEAR_PI:
        c = cos_th
        best = 0
        for i in range(1, 3):
            if R[i, i] > R[best, best]:
                best = i
        norm = math.sqrt((R[best, best] - c) / (1.0 - c))
        for i in range(3):
            out[i] = (
                (0.5 * (R[i, best] + R[best, i]) - (c if i == best else 0.0)) / (1.0 - c)
            ) / norm
        dot = out[0] * sx + out[1] * sy + out[2] * sz
        sign = 1.0 if dot >= 0.0 else -1.0
        for i in range(3):
            out[i] *= sign * th
        return
    if th < SMALL:
        th2 = th * th
        scale = 1.0 + th2 / 6.0 + 7.0 * th2 * th2 / 360.0
    else:
        scale = th / sin_th
    out[0] = scale * sx
    out[1] = scale * sy
    out[2] = scale * sz


# -- batches: the same kernels in a loop -------------------------------------------------------
@njit(cache=True)
def _vectors_to_matrices(kind, a):
    out = np.empty((a.shape[0], 3, 3))
    for j in range(a.shape[0]):
        if kind == 0:
            hat_into(a[j], out[j])
        elif kind == 1:
            exp_into(a[j], out[j])
        elif kind == 2:
            right_jacobian_into(a[j], out[j])
        else:
            right_jacobian_inverse_into(a[j], out[j])
    return out


@njit(cache=True)
def _logs(R):
    out = np.empty((R.shape[0], 3))
    for j in range(R.shape[0]):
        log_into(R[j], out[j])
    return out


def _batch(kind: int, a) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.shape[-1:] != (3,):
        raise ValueError(f"expected vectors of shape (..., 3), got shape {a.shape}")
    flat = np.ascontiguousarray(a.reshape(-1, 3))
    return _vectors_to_matrices(kind, flat).reshape(a.shape[:-1] + (3, 3))


def hat(a: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix of ``a``: ``(..., 3) -> (..., 3, 3)``."""
    return _batch(0, a)


def vee(m: np.ndarray) -> np.ndarray:
    """Inverse of :func:`hat` on the skew part: ``(..., 3, 3) -> (..., 3)``."""
    m = np.asarray(m, dtype=float)
    return 0.5 * np.stack(
        [m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]],
        axis=-1,
    )


def exp(phi: np.ndarray) -> np.ndarray:
    """Exponential map ``Exp: R³ -> SO(3)``, ``(..., 3) -> (..., 3, 3)``."""
    return _batch(1, phi)


def log(rot: np.ndarray) -> np.ndarray:
    """Logarithm map ``Log: SO(3) -> R³`` with θ ∈ [0, π], ``(..., 3, 3) -> (..., 3)``."""
    rot = np.asarray(rot, dtype=float)
    if rot.shape[-2:] != (3, 3):
        raise ValueError(f"expected rotations of shape (..., 3, 3), got shape {rot.shape}")
    flat = np.ascontiguousarray(rot.reshape(-1, 3, 3))
    return _logs(flat).reshape(rot.shape[:-2] + (3,))


def right_jacobian(phi: np.ndarray) -> np.ndarray:
    """Right Jacobian ``J_r(φ)`` with ``Exp(φ + δ) ≈ Exp(φ) Exp(J_r(φ) δ)``  (16)."""
    return _batch(2, phi)


def exp_and_right_jacobian(phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(Exp(φ), J_r(φ))``."""
    return _batch(1, phi), _batch(2, phi)


def right_jacobian_inverse(phi: np.ndarray) -> np.ndarray:
    """Inverse right Jacobian: ``Log(Exp(φ) Exp(δ)) ≈ φ + J_r⁻¹(φ) δ``  (17), finite at θ = π."""
    return _batch(3, phi)
