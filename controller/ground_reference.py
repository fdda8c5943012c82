"""The body's reference over relief: the height and tilt of the ground under the hips.

Over a terrain the command's reference (level, at a height above the base plane) is moved
onto the ground the feet stand on. At each reference step k, with the heading rotation
``H_k = S R_z(ψ_k)``, the COM's point ``p_k`` and the hips ``h_i`` (body frame):

    ē_ki = Σ_j ω_j e(q_k + H_k (h_i + s_j x̂))     the ground under hip i, averaged along the
                                                    heading (the trapezoid rule ω on 7
                                                    points s_j over [−w/2, w/2])
    ē_ki ≈ c_k + g_k · (h_i,x, h_i,y)              the plane through them (least squares)
    n_k  = (−g_x, −g_y, 1) / ‖·‖                    its normal, in the heading frame
    R_d,k = H_k T(ẑ → n_k)                         the heading tilted onto that plane
    r_k  = c_k − h (1 − n_k,z)                     the rise: the height h along n_k
    p_d,k = p_k + r_k n_S,   v_d,k += (dr/dt) n_S   (central differences over the horizon)
    w_d,k = R_d,k Log(R_d,kᵀ R_d,k+1) / Δt          (world; the last step repeats)

with ``T(ẑ → n)`` the smallest rotation taking ẑ to n, ``n_S`` the base plane's normal and
``q_k`` where the body will be: the measured COM moved by the reference's displacement
``p_k − p_0`` (the reference's point leads the body by up to the anchor's cap; on a slope the
ground under the point would ask the body to stand that lead's rise too high). The height
``h`` is kept along the tilted normal, so on a grade θ the COM stands ``h cos θ`` above the
ground plane, and a rear foot a tread below the plane stays within the leg's reach.

Averaged over a window of ``w = GROUND_WINDOW`` (0.3 m, the treads of the course's stairs),
a flight of stairs is a ramp (exactly, for treads of w on a grid of w / 6: the rule then
sums one tread's whole period wherever the window lies): the reference climbs it at the
flight's pitch, each hip at the nominal height over its tread, instead of jumping a step at
each edge with the body level (whose rear legs then cannot reach their treads). A uniform
slope stays itself (the mean of a linear function over a window is its value at the middle).
The least squares are minimum-norm, so hips on one line (a biped's) tilt about that line
only and a single hip (a monopod's) not at all.
"""

from __future__ import annotations

import numpy as np

from .so3 import log

__all__ = ["GROUND_WINDOW", "ground_under_hips", "follow_ground"]

GROUND_WINDOW = 0.3
"""m: the length along the heading over which the ground under a hip is averaged."""

_SAMPLES = GROUND_WINDOW * np.linspace(-0.5, 0.5, 7)
_WEIGHTS = np.array([0.5, 1.0, 1.0, 1.0, 1.0, 1.0, 0.5]) / 6.0  # the trapezoid rule


def _tilt(normals: np.ndarray) -> np.ndarray:
    """``T(ẑ → n)`` for unit ``normals (K, 3)``: the rotations ``(K, 3, 3)`` about ``ẑ × n``
    (Rodrigues, ``I + [a]× + [a]×² / (1 + n_z)`` with ``a = ẑ × n``)."""
    K = len(normals)
    a = np.stack([-normals[:, 1], normals[:, 0], np.zeros(K)], axis=-1)
    A = np.zeros((K, 3, 3))
    A[:, 0, 2], A[:, 1, 2] = a[:, 1], -a[:, 0]
    A[:, 2, 0], A[:, 2, 1] = -a[:, 1], a[:, 0]
    return np.eye(3) + A + (A @ A) / (1.0 + normals[:, 2])[:, None, None]


def ground_under_hips(terrain, H: np.ndarray, q: np.ndarray, hips: np.ndarray):
    """The plane under the hips at each step: ``(c (K,), normals (K, 3))``, the elevation at
    the COM and the unit normal in the heading frame (module docstring).

    ``H (K, 3, 3)``: heading rotations; ``q (K, 3)``: the COM's points; ``hips (n, 3)``.
    """
    hips = np.asarray(hips, dtype=float)
    along = hips[:, None, :] + _SAMPLES[:, None] * np.array([1.0, 0.0, 0.0])  # (n, S, 3)
    points = q[:, None, None, :] + np.einsum("kab,isb->kisa", H, along)
    e = terrain.elevation(points) @ _WEIGHTS  # (K, n)
    A = np.column_stack([np.ones(len(hips)), hips[:, 0], hips[:, 1]])
    coef = e @ np.linalg.pinv(A).T  # (K, 3): c, g_x, g_y
    n = np.stack([-coef[:, 1], -coef[:, 2], np.ones(len(coef))], axis=-1)
    return coef[:, 0], n / np.linalg.norm(n, axis=-1, keepdims=True)


def follow_ground(terrain, normal, height, R_d, w_d, p_d, v_d, hips, dt, body=None):
    """The command's reference ``R_d (K, 3, 3)``, ``w_d, p_d, v_d (K, 3)`` moved onto the
    ground under ``hips (n, 3)`` (module docstring); ``normal (3,)`` the base plane's,
    ``height`` the commanded h, ``body (3,)`` the measured COM (None: the reference's own
    points). Returns the four arrays, new."""
    q = p_d if body is None else p_d - p_d[0] + np.asarray(body, dtype=float)
    c, n = ground_under_hips(terrain, R_d, q, hips)
    rise = c - height * (1.0 - n[:, 2])
    R = R_d @ _tilt(n)
    p = p_d + rise[:, None] * normal
    v = v_d.copy()
    w = w_d.copy()
    if len(c) > 1:
        v += np.gradient(rise, dt)[:, None] * normal
        for k in range(len(c) - 1):
            w[k] = R[k] @ log(R[k].T @ R[k + 1]) / dt
        w[-1] = w[-2]
    return R, w, p, v
