"""Swing-foot trajectories, from lift-off to the foothold of (13), per leg.

In the surface frame, with phase ``s = (t − t_lift) / (t_land − t_lift)`` clipped to [0, 1]:

    tangential:  p = p_lift + (p_target − p_lift) · (3 s² − 2 s³)     (zero end velocities)
    normal:      lifted by  apex · 16 s² (1 − s)²                     (apex at s = ½)

Everything is vectorised over legs; a leg in stance simply has its trajectory unused.

Over relief the apex of each leg grows so the foot clears what it crosses
(:func:`clearing_apex`). At phase s the foot is ``b(s) = 3 s² − 2 s³`` of the way along its
ground track, at height ``ℓ(s) = z₀ + b(s)(z₁ − z₀) + apex · 16 s² (1 − s)²``; under it the
ground rises ``ē(s)`` above ``z₀ + b(s)(z₁ − z₀)`` (z₀, z₁ the ends' heights, at least the
ground's under them), taken as the highest elevation within
``FOOT_CLEARANCE`` of the foot's track point along the track (an edge the foot's side would
catch counts before the foot is over it). Then

    apex = apex₀ + max_s max(ē(s) + m, 0) / (16 s² (1 − s)²),   s = 0.15 … 0.85,

so the foot passes ``m + apex₀ · 16 s² (1 − s)²`` above everything it crosses (``m``:
:data:`SOLE_MARGIN`). Sampled where the
foot is (``b(s)``), not where the phase is, the edges next to the start and the target
count: a foot 3 cm behind a riser lifts over its edge before it reaches it. On a plane the
apex is the base one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import so3

__all__ = ["SwingPlan", "FlightSwing", "clearing_apex"]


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


def _smooth(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``b(s) = 3 s² − 2 s³`` of ``s`` clipped to [0, 1], and ``db/ds`` (0 outside)."""
    inside = (s > 0.0) & (s < 1.0)
    s = np.clip(s, 0.0, 1.0)
    return 3 * s**2 - 2 * s**3, np.where(inside, 6 * s - 6 * s**2, 0.0)


_GRAVITY = np.array([0.0, 0.0, -9.81])


@dataclass
class FlightSwing:
    """The feet in a flight (every foot up): carried with the body, tucked, then reaching for
    the landing footholds; the same questions as :class:`SwingPlan`.

    A world-frame path from lift-off to the foothold would hold the feet near the ground while
    the body rises and turns: the legs stretch, and a foot still on the ground brakes the
    turn. Here the body is predicted ballistic from the state ``(R0, w0, p0, v0)`` at ``t0``
    (``w0`` in the body frame, τ = t − t0):

        p(τ) = p0 + v0 τ + ½ g τ²,     R(τ) = R0 Exp(w0 τ),

    each foot's offset from the COM in the body frame blends from where it was at lift-off
    (``lifted (n, 3)``) to ``tucked (n, 3)`` over ``t_tuck`` after lift-off, and over the last
    ``t_reach`` before its touch-down the foot blends from that point to its foothold
    ``plan.target`` (world), each blend by ``b(s) = 3 s² − 2 s³``:

        q = p + R c,      c = lifted + b((t − t_lift)/t_tuck) (tucked − lifted)
        foot = q + b((t − t_land + t_reach)/t_reach) (target − q)
    """

    plan: SwingPlan
    R0: np.ndarray
    w0: np.ndarray
    p0: np.ndarray
    v0: np.ndarray
    t0: float
    lifted: np.ndarray
    tucked: np.ndarray
    t_tuck: float
    t_reach: float

    @property
    def t_lift(self) -> np.ndarray:
        return self.plan.t_lift

    @property
    def t_land(self) -> np.ndarray:
        return self.plan.t_land

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Desired foot positions and velocities at time ``t``, each ``(n_legs, 3)``."""
        p, v = self.reference_many(np.array([t]))
        return p[0], v[0]

    def reference_many(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Desired foot positions and velocities at ``times (T,)``, each ``(T, n_legs, 3)``."""
        times = np.asarray(times, dtype=float)
        tau = (times - self.t0)[:, None]
        p = self.p0 + self.v0 * tau + 0.5 * _GRAVITY * tau**2  # (T, 3)
        v = self.v0 + _GRAVITY * tau
        R = self.R0 @ so3.exp(tau * self.w0)  # (T, 3, 3)
        omega = R @ self.w0  # the world angular velocity (T, 3)
        b, db = _smooth((times[:, None] - self.t_lift) / self.t_tuck)  # (T, n)
        r, dr = _smooth((times[:, None] - self.t_land + self.t_reach) / self.t_reach)
        tuck = self.tucked - self.lifted
        c = self.lifted + b[..., None] * tuck  # (T, n, 3) body frame
        dc = (db / self.t_tuck)[..., None] * tuck
        arm = np.einsum("tij,tnj->tni", R, c)
        q = p[:, None] + arm
        dq = v[:, None] + np.cross(omega[:, None], arm) + np.einsum("tij,tnj->tni", R, dc)
        gap = self.plan.target - q
        foot = q + r[..., None] * gap
        dfoot = (1 - r[..., None]) * dq + (dr / self.t_reach)[..., None] * gap
        return foot, dfoot


FOOT_CLEARANCE = 0.03
"""m: how far to either side of a swing foot's track point an edge counts (a foot's width)."""

SOLE_MARGIN = 0.005
"""m: the least height of a swing foot's sole above the relief it crosses, beside the base
apex's share (a leg lags its track; with the track's ends on a sunk foot's tread, the riser at
the top of a level-9 flight caught the Quadruped's foot without it)."""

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
    # the track's ends on the ground the feet stand on: a foot sunk into a soft contact (a
    # model file's rubber feet sink 2 cm) would otherwise count its own tread as relief to
    # clear, divided by the lift's small shape next to the ends
    z0 = np.maximum(start[:, 2], terrain.elevation(start))
    z1 = np.maximum(target[:, 2], terrain.elevation(target))
    rise = ground - (z0 + _BLEND[:, None] * (z1 - z0))
    return float(apex) + np.max(np.maximum(rise + SOLE_MARGIN, 0.0) / _SHAPE[:, None], axis=0)
