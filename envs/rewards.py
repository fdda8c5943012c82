"""Reward terms: small named functions returning unweighted values, weighted in one place.

    velocity     exp(−‖v − v_d‖² / 0.25)              v, v_d world COM velocities (m/s)
    orientation  exp(−‖Log(R_dᵀ R)‖² / 0.1)            rad
    height       exp(−(h − h_d)² / 0.005)              h: COM distance to the surface (m)
    force        Σ_i ‖f_i‖² / (m g)²                   applied forces, weighted negatively
    alive        1

Each term is a compiled kernel (the step's summary calls them in one compiled call).
``reward = Σ_name WEIGHTS[name] · term(name)``; the env puts each weighted term in ``info``
as ``reward_<name>`` so the reward is exactly their sum.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "WEIGHTS",
    "velocity",
    "orientation",
    "height",
    "force",
    "alive",
    "terms",
    "tracking_errors",
    "reward_terms",
]

WEIGHTS: dict[str, float] = {
    "velocity": 1.0,
    "orientation": 0.5,
    "height": 0.5,
    "force": -0.05,
    "alive": 0.25,
}


@njit(cache=True, nogil=True, inline="always")
def _sq(a, b):
    total = 0.0
    for k in range(a.shape[0]):
        d = a[k] - b[k]
        total += d * d
    return total


@njit(cache=True, nogil=True, inline="always")
def velocity(v, v_d):
    return math.exp(-_sq(v, v_d) / 0.25)


@njit(cache=True, nogil=True, inline="always")
def orientation(err):
    return math.exp(-_sq(err, np.zeros(3)) / 0.1)


@njit(cache=True, nogil=True, inline="always")
def height(h, h_d):
    return math.exp(-((h - h_d) ** 2) / 0.005)


@njit(cache=True, nogil=True, inline="always")
def force(forces, weight):
    total = 0.0
    for x in forces.ravel():
        total += x * x
    return total / weight**2


@njit(cache=True, nogil=True, inline="always")
def alive():
    return 1.0


@njit(cache=True, nogil=True, inline="always")
def terms(v, v_d, err, h, h_d, forces, weight):
    """The unweighted terms ``(5,)`` in the order of :data:`WEIGHTS`' keys."""
    return np.array(
        [velocity(v, v_d), orientation(err), height(h, h_d), force(forces, weight), alive()]
    )


@njit(cache=True, nogil=True, inline="always")
def tracking_errors(v, v_d, err, p, p_d):
    """``(‖v − v_d‖, ‖Log(R_dᵀ R)‖, ‖p − p_d‖)``: the errors a step reports, ``(3,)``."""
    return np.array(
        [math.sqrt(_sq(v, v_d)), math.sqrt(_sq(err, np.zeros(3))), math.sqrt(_sq(p, p_d))]
    )


def reward_terms(v, v_d, orient_err, h, h_d, forces, weight) -> dict[str, float]:
    """Weighted terms, keyed by name; their sum is the reward."""
    f64 = np.ascontiguousarray
    raw = terms(
        f64(v, dtype=float),
        f64(v_d, dtype=float),
        f64(orient_err, dtype=float),
        float(h),
        float(h_d),
        f64(forces, dtype=float),
        float(weight),
    )
    return {name: WEIGHTS[name] * float(value) for name, value in zip(WEIGHTS, raw, strict=True)}
