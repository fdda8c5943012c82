"""Swing-foot trajectories, from lift-off to the foothold of (13), per leg.

In the surface frame, with phase ``s = (t − t_lift) / (t_land − t_lift)`` clipped to [0, 1]:

    tangential:  p = p_lift + (p_target − p_lift) · (3 s² − 2 s³)     (zero end velocities)
    normal:      lifted by  apex · 16 s² (1 − s)²                     (apex at s = ½)

Everything is vectorised over legs; a leg in stance simply has its trajectory unused.

Over relief the apex of each leg grows so the foot clears what it crosses
(:func:`clearing_apex`). At phase s the foot is ``b(s) = 3 s² − 2 s³`` of the way along its
ground track, at height ``ℓ(s) = z₀ + b(s)(z₁ − z₀) + apex · 16 s² (1 − s)²``; under it the
ground rises ``ē(s)`` above ``z₀ + b(s)(z₁ − z₀)``, taken as the highest elevation within
``FOOT_CLEARANCE`` of the foot's track point along the track (an edge the foot's side would
catch counts before the foot is over it). Then

    apex = apex₀ + max_s max(ē(s), 0) / (16 s² (1 − s)²),   s = 0.15 … 0.85,

so the foot passes ``apex₀ · 16 s² (1 − s)²`` above everything it crosses. Sampled where the
foot is (``b(s)``), not where the phase is, the edges next to the start and the target
count: a foot 3 cm behind a riser lifts over its edge before it reaches it. On a plane the
apex is the base one.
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


FOOT_CLEARANCE = 0.03
"""m: how far to either side of a swing foot's track point an edge counts (a foot's width)."""

_SAMPLES = np.linspace(0.15, 0.85, 15)
_SHAPE = 16 * _SAMPLES**2 * (1 - _SAMPLES) ** 2
_BLEND = 3 * _SAMPLES**2 - 2 * _SAMPLES**3
_AROUND = np.array([-1.0, -0.5, 0.0, 0.5, 1.0]) * FOOT_CLEARANCE


def clearing_apex(terrain, start: np.ndarray, target: np.ndarray, apex: float) -> np.ndarray:
    """Per-leg apex ``(L,)`` that lifts the feet over the relief between ``start`` and
    ``target (L, 3)`` (module docstring); ``apex`` on a plane."""
    if not terrain.relief:
        return np.full(len(start), float(apex))
    delta = target - start
    length = np.linalg.norm(delta[:, :2], axis=-1, keepdims=True)
    along = np.zeros_like(delta)
    along[:, :2] = delta[:, :2] / np.maximum(length, 1e-9)
    track = start + _BLEND[:, None, None] * delta  # (S, L, 3): where the foot is at each s
    around = track[:, :, None, :] + _AROUND[:, None] * along[:, None, :]  # (S, L, 5, 3)
    ground = terrain.elevation(around).max(axis=-1)  # (S, L)
    rise = ground - (start[:, 2] + _BLEND[:, None] * delta[:, 2])
    return float(apex) + np.max(np.maximum(rise, 0.0) / _SHAPE[:, None], axis=0)
