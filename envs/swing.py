"""Swing-foot trajectories, from lift-off to the foothold of (13), per leg.

In the surface frame, with phase ``s = (t − t_lift) / (t_land − t_lift)`` clipped to [0, 1]:

    tangential:  p = p_lift + (p_target − p_lift) · (3 s² − 2 s³)     (zero end velocities)
    normal:      lifted by  apex · 16 s² (1 − s)²                     (apex at s = ½)

Everything is vectorised over legs; a leg in stance simply has its trajectory unused.

Over relief the apex of each leg grows so the foot clears what it crosses
(:func:`clearing_apex`): with ``ē(s)`` the terrain's rise above the straight line between the
elevations at lift-off and at the target, ``apex_i = apex + max_s ē(s) / (16 s² (1 − s)²)``
over s = 0.2 … 0.8. On a plane ``ē = 0`` and the apex is the base one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SwingPlan", "clearing_apex"]


@dataclass
class SwingPlan:
    """Per-leg swing data, all world frame: ``start, target (n_legs, 3)``, times and
    ``apex`` (m) ``(n_legs,)``."""

    start: np.ndarray
    target: np.ndarray
    t_lift: np.ndarray
    t_land: np.ndarray
    normal: np.ndarray
    apex: np.ndarray

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Desired foot positions and velocities at time ``t``, each ``(n_legs, 3)``."""
        p, v = self.reference_many(np.array([t]))
        return p[0], v[0]

    def reference_many(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Desired foot positions and velocities at ``times (T,)``, each ``(T, n_legs, 3)``."""
        span = np.maximum(self.t_land - self.t_lift, 1e-6)
        s = np.clip((np.asarray(times)[:, None] - self.t_lift) / span, 0.0, 1.0)
        inside = (s > 0.0) & (s < 1.0)
        blend = 3 * s**2 - 2 * s**3
        dblend = np.where(inside, (6 * s - 6 * s**2) / span, 0.0)
        lift = self.apex * 16 * s**2 * (1 - s) ** 2
        dlift = np.where(
            inside, self.apex * 16 * (2 * s * (1 - s) ** 2 - 2 * s**2 * (1 - s)) / span, 0.0
        )
        delta = self.target - self.start
        n = self.normal
        p = self.start + blend[..., None] * delta + lift[..., None] * n
        v = dblend[..., None] * delta + dlift[..., None] * n
        return p, v


_SAMPLES = np.linspace(0.2, 0.8, 7)
_SHAPE = 16 * _SAMPLES**2 * (1 - _SAMPLES) ** 2


def clearing_apex(terrain, start: np.ndarray, target: np.ndarray, apex: float) -> np.ndarray:
    """Per-leg apex ``(L,)`` that lifts the feet over the relief between ``start`` and
    ``target (L, 3)`` (module docstring); ``apex`` where nothing rises above the line."""
    if not terrain.relief:
        return np.full(len(start), float(apex))
    s = _SAMPLES[:, None, None]
    path = start + s * (target - start)  # (S, L, 3): the straight ground track
    e = terrain.elevation(path)
    e0, e1 = terrain.elevation(start), terrain.elevation(target)
    blend = 3 * _SAMPLES**2 - 2 * _SAMPLES**3
    rise = e - (e0 + blend[:, None] * (e1 - e0))
    return apex + np.max(np.maximum(rise, 0.0) / _SHAPE[:, None], axis=0)
