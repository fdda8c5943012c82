"""The env's force map of one control period in compiled code: the action's forces, projected
onto the friction pyramid (14) and the swing condition (15), for every foot in one call.

A numba twin of :meth:`ForceLimits.from_unit <so3loco.controller.surface.ForceLimits.
from_unit>` followed by :meth:`ForceLimits.project <so3loco.controller.surface.ForceLimits.
project>` (the readable reference, which it matches to rounding; the tests hold it to it).
Per foot i with contact frame ``F_i = [t₁ t₂ n]`` (world):

    "grf" action a_i ∈ [-1, 1]³:   f_n = f_n,min,i + (a_n + 1)/2 · (f_max − f_n,min,i)
                                   f_i = F_i (a_t μ (f_n + f_pull,i), f_n)
    base forces b_i (a residual):  f_i = b_i + s S clip(a_i, −1, 1)

then the projection: ``l = F_iᵀ f_i``, ``l_n`` clipped to ``[f_n,min,i, f_max]``, ``l_t`` to
``±μ (l_n + f_pull,i)``, ``f_i = F_i l`` in stance and 0 in swing.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["leg_forces"]


@njit(cache=True, nogil=True, inline="always")
def _clip(x, lo, hi):
    return min(max(x, lo), hi)


@njit(cache=True, nogil=True)
def leg_forces(action, base, scale, S, contact, mu, fn_min, fn_max, f_pull, frames):
    """World forces ``(n, 3)`` of the period (module docstring).

    Args:
        action: ``(n, 3)``, the action per foot.
        base: ``(n, 3)`` base forces (world) the scaled action adds to, or ``(0, 3)`` for the
            ``"grf"`` map of the action itself.
        scale: the residual's scale s (N); ``S (3, 3)`` the frame it is written in.
        contact: ``(n,)`` bool, stance.
        mu, fn_max: the robot's; ``fn_min``, ``f_pull``: ``(n,)`` per foot; ``frames``:
            ``(n, 3, 3)`` contact frames, columns t₁, t₂, n.
    """
    n = contact.shape[0]
    out = np.zeros((n, 3))
    from_unit = base.shape[0] == 0
    for i in range(n):
        F = frames[i]
        ax = _clip(action[i, 0], -1.0, 1.0)
        ay = _clip(action[i, 1], -1.0, 1.0)
        az = _clip(action[i, 2], -1.0, 1.0)
        if from_unit:
            fn = fn_min[i] + 0.5 * (az + 1.0) * (fn_max - fn_min[i])
            cap = mu * (fn + f_pull[i])
            lx, ly = ax * cap, ay * cap
            fx = F[0, 0] * lx + F[0, 1] * ly + F[0, 2] * fn
            fy = F[1, 0] * lx + F[1, 1] * ly + F[1, 2] * fn
            fz = F[2, 0] * lx + F[2, 1] * ly + F[2, 2] * fn
        else:
            fx = base[i, 0] + scale * (S[0, 0] * ax + S[0, 1] * ay + S[0, 2] * az)
            fy = base[i, 1] + scale * (S[1, 0] * ax + S[1, 1] * ay + S[1, 2] * az)
            fz = base[i, 2] + scale * (S[2, 0] * ax + S[2, 1] * ay + S[2, 2] * az)
        if not contact[i]:
            continue
        lx = F[0, 0] * fx + F[1, 0] * fy + F[2, 0] * fz
        ly = F[0, 1] * fx + F[1, 1] * fy + F[2, 1] * fz
        ln = F[0, 2] * fx + F[1, 2] * fy + F[2, 2] * fz
        ln = _clip(ln, fn_min[i], fn_max)
        cap = mu * (ln + f_pull[i])
        lx = _clip(lx, -cap, cap)
        ly = _clip(ly, -cap, cap)
        for k in range(3):
            out[i, k] = F[k, 0] * lx + F[k, 1] * ly + F[k, 2] * ln
    return out
