"""Euler-angle charts of SO(3) for the convex MPC: angles from a rotation and back.

Angles are stored in the order of the axes they turn about, ``Θ = (θ_x, θ_y, θ_z)``. A chart
names the order in which the rotations compose and which axis is its *large* one, the axis
about which the convex MPC keeps the rotation exact while the other two are small:

| chart  | composition                   | large axis | singular at              |
|--------|-------------------------------|------------|--------------------------|
| "zyx"  | R = R_z(θ_z) R_y(θ_y) R_x(θ_x) | z (yaw)    | θ_y = ±90° (pitch)       |
| "yxz"  | R = R_y(θ_y) R_x(θ_x) R_z(θ_z) | y (pitch)  | θ_x = ±90° (roll)        |
| "xyz"  | R = R_x(θ_x) R_y(θ_y) R_z(θ_z) | x (roll)   | θ_y = ±90° (pitch)       |

"zyx" is roll-pitch-yaw, the chart of Di Carlo et al. (IROS 2018); "yxz" is the pitch-first
chart a back-flip needs (its pitch can turn a full circle), "xyz" the roll-first chart a
side flip needs. With the two small angles near
zero, both give ``Θ̇ ≈ R_L(θ_L)ᵀ ω`` (ω world frame, L the large axis): the linearisation
the convex MPC uses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["EulerChart", "CHARTS", "get_chart", "axis_rotation"]


def axis_rotation(axis: int, angle: np.ndarray) -> np.ndarray:
    """Rotation about coordinate axis ``axis`` (0, 1, 2) by ``angle (...)``: ``(..., 3, 3)``."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(angle.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., i, j] = -s
    out[..., j, i] = s
    return out


@dataclass(frozen=True)
class EulerChart:
    """A composition order of three axis rotations; ``order[0]`` is applied last (leftmost)."""

    name: str
    order: tuple[int, int, int]

    @property
    def large_axis(self) -> int:
        """The axis of the leftmost rotation, exact in the convex MPC's linearisation."""
        return self.order[0]

    def matrix(self, theta: np.ndarray) -> np.ndarray:
        """``R (..., 3, 3)`` from ``Θ (..., 3)`` = (θ_x, θ_y, θ_z)."""
        theta = np.asarray(theta, dtype=float)
        a, b, c = self.order
        return (
            axis_rotation(a, theta[..., a])
            @ axis_rotation(b, theta[..., b])
            @ axis_rotation(c, theta[..., c])
        )

    def angles(self, R: np.ndarray) -> np.ndarray:
        """``Θ (..., 3)`` of ``R (..., 3, 3)``, the large angle in (−π, π].

        For ``R = R_a(α) R_b(β) R_c(γ)`` with (a, b, c) a cyclic or anti-cyclic permutation:
        ``β = asin(±R[a, c])``, ``α = atan2(∓R[b, c], R[c, c])``, ``γ = atan2(∓R[a, b], R[a, a])``.
        """
        R = np.asarray(R, dtype=float)
        a, b, c = self.order
        # sign +1 when (a, b, c) is a cyclic permutation of (0, 1, 2)
        sign = 1.0 if (a, b, c) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
        out = np.empty(R.shape[:-2] + (3,))
        out[..., b] = np.arcsin(np.clip(sign * R[..., a, c], -1.0, 1.0))
        out[..., a] = np.arctan2(-sign * R[..., b, c], R[..., c, c])
        out[..., c] = np.arctan2(-sign * R[..., a, b], R[..., a, a])
        return out


CHARTS: dict[str, EulerChart] = {
    "zyx": EulerChart("zyx", (2, 1, 0)),
    "yxz": EulerChart("yxz", (1, 0, 2)),
    "xyz": EulerChart("xyz", (0, 1, 2)),
}


def get_chart(name: str) -> EulerChart:
    """The chart ``name``; ``ValueError`` naming the valid ones otherwise."""
    try:
        return CHARTS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown Euler chart {name!r}; valid charts: {sorted(CHARTS)}") from None
