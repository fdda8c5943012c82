"""Contact surfaces and the force constraints (14), (15) and section V-C written on them.

A surface is a plane through ``origin`` whose frame ``rotation = [t₁ t₂ n]`` holds two
tangents and the normal (world frame). The ground is the identity; the wall of section V-C
is the plane x = 0 facing −x, so a robot climbing it is the ground robot pitched by −90°.

With the force written in the surface frame, ``f_t = (t₁·f, t₂·f)``, ``f_n = n·f``, one form
serves both cases (``f_pull = 0`` on the ground):

    |f_t,j| ≤ μ (f_n + f_pull),     f_n,min ≤ f_n ≤ f_max                (14), V-C
    f = 0 for a swing leg                                               (15)

with ``f_n,min = f_min`` on the ground and ``-min(f_pull, f_max)`` on the wall. V-C prints
``μ (f_pull − f_n)`` with the normal counted into the wall; here f_n counts away from it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .robots import Robot

__all__ = ["Surface", "GROUND", "WALL", "ForceLimits"]

_BIG = 1e9  # stands for an infinite bound in the QP


@dataclass(frozen=True)
class Surface:
    """A contact plane.

    Attributes:
        name: "ground" or "wall".
        origin: a point on the plane (world, m).
        rotation: columns t₁, t₂, n (world), ``(3, 3)`` as nested tuples.
        f_pull: adhesion force a stance foot can pull with (N); 0 on the ground.
        q_p: the position weight Q̃_p (world axes) the controllers use on this surface when
            no settings are given; None keeps the controller's own default (Table I's
            (1, 1, 50), which weights the height above the ground).
        start_offset: where on the plane an episode starts, from ``origin`` (world, m): the
            wall's start is 1 m up, clear of the floor.
    """

    name: str
    origin: tuple[float, float, float]
    rotation: tuple[tuple[float, float, float], ...]
    f_pull: float = 0.0
    q_p: tuple[float, float, float] | None = None
    start_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    _r: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        r = np.array(self.rotation, dtype=float)
        if r.shape != (3, 3) or not np.allclose(r.T @ r, np.eye(3), atol=1e-9):
            raise ValueError(f"surface {self.name!r}: rotation must be orthonormal 3x3")
        object.__setattr__(self, "_r", r)

    @property
    def frame(self) -> np.ndarray:
        """``[t₁ t₂ n]`` as a ``(3, 3)`` array."""
        return self._r

    @property
    def normal(self) -> np.ndarray:
        return self._r[:, 2]

    def height(self, points: np.ndarray) -> np.ndarray:
        """Signed distance of points ``(..., 3)`` along the normal."""
        return (np.asarray(points) - np.array(self.origin)) @ self.normal

    def project(self, points: np.ndarray) -> np.ndarray:
        """Orthogonal projection of points ``(..., 3)`` onto the plane."""
        points = np.asarray(points, dtype=float)
        return points - self.height(points)[..., None] * self.normal


GROUND = Surface("ground", (0.0, 0.0, 0.0), ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)))
# Wall x = 0, normal −x; body forward (t₁) points up (+z), t₂ = n × t₁ = +y.
# Q̃_p = (20, 1, 20) is section V-C's: the ground's (1, 1, 50) would put its 50 on world z,
# the climbing direction, and leave the distance from the wall (x) at 1. Measured while
# making the change (5 seeds, trot 0.3 m/s, 10 s): NMPC orientation RMSE 0.021 -> 0.013 rad,
# position 0.022 -> 0.019 m; the surface-frame convex MPC, whose weights act on (climb,
# lateral, normal), 0.010 -> 0.017 rad and 0.056 -> 0.017 m: with V-C's weights both weight
# the same axes.
WALL = Surface(
    "wall",
    (0.0, 0.0, 0.0),
    ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)),
    f_pull=666.0,
    q_p=(20.0, 1.0, 20.0),
    start_offset=(0.0, 0.0, 1.0),
)


@dataclass(frozen=True)
class ForceLimits:
    """Per-foot force limits of a robot on a surface, in the surface frame."""

    mu: float
    fn_min: float
    fn_max: float
    f_pull: float
    frame: np.ndarray  # (3, 3) columns t₁, t₂, n

    @classmethod
    def of(cls, robot: Robot, surface: Surface) -> ForceLimits:
        fn_min = robot.f_min if surface.f_pull <= 0 else -min(surface.f_pull, robot.f_max)
        return cls(robot.mu, fn_min, robot.f_max, surface.f_pull, surface.frame)

    def key(self) -> tuple:
        """A hashable identity of these limits (for caches)."""
        return (self.mu, self.fn_min, self.fn_max, self.f_pull, self.frame.tobytes())

    def rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Constraint rows for one foot: ``lo ≤ C f ≤ hi`` with C ``(5, 3)``.

        Rows: ``t₁ − μn ≤ μ f_pull``, ``t₁ + μn ≥ −μ f_pull``, the same for t₂, and
        ``f_n,min ≤ n·f ≤ f_max``.
        """
        t1, t2, n = self.frame.T
        mu, mp = self.mu, self.mu * self.f_pull
        c = np.stack([t1 - mu * n, t1 + mu * n, t2 - mu * n, t2 + mu * n, n])
        lo = np.array([-_BIG, -mp, -_BIG, -mp, self.fn_min])
        hi = np.array([mp, _BIG, mp, _BIG, self.fn_max])
        return c, lo, hi

    def project(self, forces: np.ndarray, contact: np.ndarray) -> np.ndarray:
        """A feasible point near each force: clip f_n, then clip f_t to the pyramid.

        ``forces (..., n_legs, 3)`` world, ``contact (..., n_legs)`` bool; swing legs get 0.
        """
        local = np.asarray(forces, dtype=float) @ self.frame
        fn = np.clip(local[..., 2], self.fn_min, self.fn_max)
        cap = self.mu * (fn + self.f_pull)
        ft = np.clip(local[..., :2], -cap[..., None], cap[..., None])
        out = np.concatenate([ft, fn[..., None]], axis=-1) @ self.frame.T
        return np.where(np.asarray(contact)[..., None], out, 0.0)

    def to_unit(self, forces: np.ndarray) -> np.ndarray:
        """Map world forces ``(..., 3)`` into the normalised box [-1, 1]³ (see ``from_unit``)."""
        local = np.asarray(forces, dtype=float) @ self.frame
        fn = np.clip(local[..., 2], self.fn_min, self.fn_max)
        cap = self.mu * (fn + self.f_pull)
        a_n = 2.0 * (fn - self.fn_min) / (self.fn_max - self.fn_min) - 1.0
        safe = np.where(cap > 1e-9, cap, 1.0)
        a_t = np.where(cap[..., None] > 1e-9, local[..., :2] / safe[..., None], 0.0)
        return np.clip(np.concatenate([a_t, a_n[..., None]], axis=-1), -1.0, 1.0)

    def from_unit(self, action: np.ndarray) -> np.ndarray:
        """The action map of the ``"grf"`` mode, box [-1, 1]³ → friction pyramid, per foot.

            f_n = f_n,min + (a_n + 1)/2 · (f_max − f_n,min)
            f_t = a_t · μ (f_n + f_pull)

        It maps the box onto the feasible set of (14) one-to-one, so every action is a
        feasible force and every feasible force has one action (``to_unit``).
        """
        a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        fn = self.fn_min + 0.5 * (a[..., 2] + 1.0) * (self.fn_max - self.fn_min)
        ft = a[..., :2] * (self.mu * (fn + self.f_pull))[..., None]
        return np.concatenate([ft, fn[..., None]], axis=-1) @ self.frame.T
