"""The SO(3) maps the compiled kernels share, for one element: numba twins of
:mod:`so3loco.controller.so3` (the readable reference, which they match to ~1e-15; the tests
hold them to it)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .so3 import _NEAR_PI, _SMALL

__all__ = ["log_into"]


@njit(cache=True, inline="always")
def log_into(R, out):
    """Log of a 3×3 rotation into ``out (3,)`` (as :func:`so3.log`, near-π branch included)."""
    sx = 0.5 * (R[2, 1] - R[1, 2])
    sy = 0.5 * (R[0, 2] - R[2, 0])
    sz = 0.5 * (R[1, 0] - R[0, 1])
    sin_th = math.sqrt(sx * sx + sy * sy + sz * sz)
    cos_th = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    th = math.atan2(sin_th, cos_th)
    if th > _NEAR_PI:
        c = cos_th
        best = 0
        diag = np.empty(3)
        for i in range(3):
            diag[i] = (R[i, i] - c) / (1.0 - c)
        for i in range(1, 3):
            if diag[i] > diag[best]:
                best = i
        norm = math.sqrt(diag[best])
        ax = np.empty(3)
        for i in range(3):
            ax[i] = (
                (0.5 * (R[i, best] + R[best, i]) - (c if i == best else 0.0)) / (1.0 - c)
            ) / norm
        sign = 1.0 if ax[0] * sx + ax[1] * sy + ax[2] * sz >= 0.0 else -1.0
        out[0] = sign * th * ax[0]
        out[1] = sign * th * ax[1]
        out[2] = sign * th * ax[2]
        return
    th2 = th * th
    if th < _SMALL:
        scale = 1.0 + th2 / 6.0 + 7.0 * th2 * th2 / 360.0
    else:
        scale = th / sin_th
    out[0] = scale * sx
    out[1] = scale * sy
    out[2] = scale * sz
