"""Reward terms: small named functions returning unweighted values, weighted in one place.

    velocity     exp(−‖v − v_d‖² / 0.25)              v, v_d world COM velocities (m/s)
    orientation  exp(−‖Log(R_dᵀ R)‖² / 0.1)            rad
    height       exp(−(h − h_d)² / 0.005)              h: COM distance to the surface (m)
    force        Σ_i ‖f_i‖² / (m g)²                   applied forces, weighted negatively
    alive        1

``reward = Σ_name WEIGHTS[name] · term(name)``; the env puts each weighted term in ``info``
as ``reward_<name>`` so the reward is exactly their sum.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["WEIGHTS", "velocity", "orientation", "height", "force", "alive", "reward_terms"]

WEIGHTS: dict[str, float] = {
    "velocity": 1.0,
    "orientation": 0.5,
    "height": 0.5,
    "force": -0.05,
    "alive": 0.25,
}


def velocity(v: np.ndarray, v_d: np.ndarray) -> float:
    d = np.subtract(v, v_d, dtype=float)
    return math.exp(-float(d @ d) / 0.25)


def orientation(err: np.ndarray) -> float:
    err = np.asarray(err, dtype=float)
    return math.exp(-float(err @ err) / 0.1)


def height(h: float, h_d: float) -> float:
    return math.exp(-((h - h_d) ** 2) / 0.005)


def force(forces: np.ndarray, weight: float) -> float:
    f = np.ravel(forces).astype(float, copy=False)
    return float(f @ f) / weight**2


def alive() -> float:
    return 1.0


def reward_terms(v, v_d, orient_err, h, h_d, forces, weight) -> dict[str, float]:
    """Weighted terms, keyed by name; their sum is the reward."""
    raw = {
        "velocity": velocity(v, v_d),
        "orientation": orientation(orient_err),
        "height": height(h, h_d),
        "force": force(forces, weight),
        "alive": alive(),
    }
    return {name: WEIGHTS[name] * value for name, value in raw.items()}
