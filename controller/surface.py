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

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .robots import Robot

__all__ = [
    "Surface",
    "GROUND",
    "WALL",
    "ForceLimits",
    "contact_frames",
    "plane_limits",
    "project_into",
    "from_unit_into",
    "leg_forces",
]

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
    _o: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        r = np.array(self.rotation, dtype=float)
        if r.shape != (3, 3) or not np.allclose(r.T @ r, np.eye(3), atol=1e-9):
            raise ValueError(f"surface {self.name!r}: rotation must be orthonormal 3x3")
        object.__setattr__(self, "_r", r)
        object.__setattr__(self, "_o", np.array(self.origin, dtype=float))

    @property
    def frame(self) -> np.ndarray:
        """``[t₁ t₂ n]`` as a ``(3, 3)`` array."""
        return self._r

    @property
    def normal(self) -> np.ndarray:
        return self._r[:, 2]

    @property
    def point(self) -> np.ndarray:
        """``origin`` as a ``(3,)`` array (shared: do not write to it)."""
        return self._o

    def height(self, points: np.ndarray) -> np.ndarray:
        """Signed distance of points ``(..., 3)`` along the normal."""
        return (np.asarray(points) - self._o) @ self.normal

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


def contact_frames(normals: np.ndarray, base: np.ndarray) -> np.ndarray:
    """Contact frames ``[t₁ t₂ n]`` ``(..., 3, 3)`` for unit ``normals (..., 3)`` (world).

    t₁ is the base frame's t₁ ``base[:, 0]`` with its normal part removed, t₂ = n × t₁: on a
    patch whose normal is the base's, the frame is the base frame itself. The base's t₁ must
    not lie along a normal (a face at right angles to the surface).
    """
    n = np.asarray(normals, dtype=float)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    base = np.asarray(base, dtype=float)
    t1 = base[:, 0] - np.sum(n * base[:, 0], axis=-1, keepdims=True) * n
    t1 = t1 / np.linalg.norm(t1, axis=-1, keepdims=True)
    t2 = np.cross(n, t1)
    return np.stack([t1, t2, n], axis=-1)


@dataclass(frozen=True)
class ForceLimits:
    """Force limits of a robot's feet, each written in its contact frame.

    ``frame`` is one ``(3, 3)`` frame ``[t₁ t₂ n]`` (world) for every contact (a plane), or
    one per contact point, ``(..., 3, 3)``: the planner's ``(N, n_legs, 3, 3)`` holds the
    frame at the foothold of leg i at step k, from the terrain's normal there. ``fn_min`` and
    ``f_pull`` are scalars, or arrays of the points' shape ``(...)`` beside a per-point frame
    (a foot on a wall pulls, a foot on the floor does not). ``mu`` and ``fn_max`` are the
    robot's.

    Every method takes forces whose leading axes match the points' (or broadcast to them).
    """

    mu: float
    fn_min: float | np.ndarray
    fn_max: float
    f_pull: float | np.ndarray
    frame: np.ndarray  # (3, 3) or (..., 3, 3): columns t₁, t₂, n

    @classmethod
    def of(cls, robot: Robot, surface: Surface) -> ForceLimits:
        """The limits of ``robot`` on the plane ``surface``: one frame for every foot."""
        fn_min = robot.f_min if surface.f_pull <= 0 else -min(surface.f_pull, robot.f_max)
        return cls(robot.mu, fn_min, robot.f_max, surface.f_pull, surface.frame)

    @classmethod
    def at_contacts(cls, robot: Robot, frames: np.ndarray, f_pull=0.0) -> ForceLimits:
        """Per-point limits: ``frames (..., 3, 3)``, adhesion ``f_pull`` (scalar or ``(...)``).

        ``f_n,min`` is the robot's f_min where a point has no pull and ``−min(f_pull, f_max)``
        where it has, as :meth:`of` sets it for a whole surface.
        """
        frames = np.asarray(frames, dtype=float)
        if frames.ndim < 3 or frames.shape[-2:] != (3, 3):
            raise ValueError(f"contact frames must be (..., 3, 3), got shape {frames.shape}")
        pull = np.broadcast_to(np.asarray(f_pull, dtype=float), frames.shape[:-2]).copy()
        fn_min = np.where(pull > 0.0, -np.minimum(pull, robot.f_max), robot.f_min)
        return cls(robot.mu, fn_min, robot.f_max, pull, frames)

    def valid(self) -> bool:
        """The solve's cheap pass over what a robot's numbers set (``mu``, ``fn_max``, a
        scalar ``fn_min``): finite and in range; :meth:`check` names what is wrong."""
        mu, fn_max, fn_min = self.mu, self.fn_max, self.fn_min
        ok = math.isfinite(mu) and mu >= 0.0 and math.isfinite(fn_max)
        if ok and np.ndim(fn_min) == 0:
            ok = math.isfinite(fn_min)
        return ok

    def check(self) -> None:
        """``ValueError`` naming the first limit that is not finite or out of range: ``mu``
        and ``fn_max`` finite with ``mu ≥ 0``, ``fn_min`` finite, ``f_pull`` finite and ``≥ 0``
        (limits with no feasible force, ``fn_min > fn_max``, are the solve's to report: its QP
        fails and the shifted plan serves)."""
        mu, fn_max = float(self.mu), float(self.fn_max)
        fn_min, f_pull = np.asarray(self.fn_min, float), np.asarray(self.f_pull, float)
        if not (np.isfinite(mu) and mu >= 0.0):
            raise ValueError(f"force limits: mu must be finite and >= 0, got {self.mu!r}")
        if not np.isfinite(fn_max):
            raise ValueError(f"force limits: fn_max must be finite, got {self.fn_max!r}")
        if not np.all(np.isfinite(fn_min)):
            raise ValueError(f"force limits: fn_min must be finite, got {self.fn_min!r}")
        if not (np.all(np.isfinite(f_pull)) and np.all(f_pull >= 0.0)):
            raise ValueError(f"force limits: f_pull must be finite and >= 0, got {self.f_pull!r}")
        if not np.all(np.isfinite(self.frame)):
            raise ValueError("force limits: frame is not finite")

    @property
    def uniform(self) -> bool:
        """One frame and one set of bounds for every contact point."""
        return np.ndim(self.frame) == 2 and np.ndim(self.fn_min) == 0 and np.ndim(self.f_pull) == 0

    def at(self, index) -> ForceLimits:
        """The limits of the points ``index`` selects (``k`` for step k's feet, or
        ``(ks, legs)`` for a list of stance points); uniform limits are returned as they are."""
        if self.uniform:
            return self
        pick = lambda a: np.asarray(a)[index] if np.ndim(a) else a  # noqa: E731
        return ForceLimits(
            self.mu, pick(self.fn_min), self.fn_max, pick(self.f_pull), self.frame[index]
        )

    def key(self) -> tuple:
        """A hashable identity of these limits (for caches); made once, as the limits are
        immutable."""
        key = self.__dict__.get("_key")
        if key is None:
            as_key = lambda a: float(a) if np.ndim(a) == 0 else np.asarray(a, float).tobytes()  # noqa: E731
            key = (
                self.mu,
                as_key(self.fn_min),
                self.fn_max,
                as_key(self.f_pull),
                np.asarray(self.frame, dtype=float).tobytes(),
            )
            self.__dict__["_key"] = key  # a frozen dataclass: its own dict, not setattr
        return key

    def per_point(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(fn_min (n,), f_pull (n,), frames (n, 3, 3))`` of ``n`` contact points, uniform
        limits repeated: the arrays the compiled force map
        (:func:`leg_forces`) takes (:meth:`points`). Made once per ``n``."""
        cache = self.__dict__.setdefault("_per_point", {})
        arrays = cache.get(n)
        if arrays is None:
            frames = np.shape(self.frame)[:-2]
            if frames not in ((), (n,)):
                raise ValueError(f"limits of points {frames} asked for {n} points")
            arrays = cache[n] = self.points((n,))
        return arrays

    def rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Constraint rows per contact point: ``lo ≤ C f ≤ hi`` with C ``(..., 5, 3)``, lo and
        hi ``(..., 5)`` (``(5, 3)``, ``(5,)`` for uniform limits).

        Rows: ``t₁ − μn ≤ μ f_pull``, ``t₁ + μn ≥ −μ f_pull``, the same for t₂, and
        ``f_n,min ≤ n·f ≤ f_max``.
        """
        frame = np.asarray(self.frame, dtype=float)
        t1, t2, n = frame[..., :, 0], frame[..., :, 1], frame[..., :, 2]
        mu = self.mu
        c = np.stack([t1 - mu * n, t1 + mu * n, t2 - mu * n, t2 + mu * n, n], axis=-2)
        shape = frame.shape[:-2]
        mp = np.broadcast_to(mu * np.asarray(self.f_pull, dtype=float), shape)
        fn_min = np.broadcast_to(np.asarray(self.fn_min, dtype=float), shape)
        big = np.full(shape, _BIG)
        lo = np.stack([-big, -mp, -big, -mp, fn_min], axis=-1)
        hi = np.stack([mp, big, mp, big, np.full(shape, self.fn_max)], axis=-1)
        return c, lo, hi

    def stacked_rows(
        self, ks: np.ndarray, legs: np.ndarray, basis: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The rows of (14) for the stance points ``(ks[j], legs[j])``, stacked for a QP over
        their forces ``(f_0, f_1, …)``: C block-diagonal ``(5 n_f, 3 n_f)``, lo, hi ``(5 n_f,)``.

        ``basis (3, 3)``: the forces are the variables in that frame (world when None), so
        each block is ``C_j basis``.
        """
        c, lo, hi = self.at((ks, legs)).rows()
        n_f = len(ks)
        c = np.broadcast_to(c, (n_f, 5, 3))
        if basis is not None:
            c = c @ basis
        C = np.zeros((n_f, 5, n_f, 3))
        C[np.arange(n_f), :, np.arange(n_f), :] = c
        lo = np.broadcast_to(lo, (n_f, 5)).reshape(-1)
        hi = np.broadcast_to(hi, (n_f, 5)).reshape(-1)
        return C.reshape(5 * n_f, 3 * n_f), lo.copy(), hi.copy()

    def _local(self, forces: np.ndarray) -> np.ndarray:
        """World forces ``(..., 3)`` in their points' frames."""
        if self.frame.ndim == 2:
            return forces @ self.frame
        return (forces[..., None, :] @ self.frame)[..., 0, :]

    def points(self, shape: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(fn_min (n,), f_pull (n,), frames (n, 3, 3))`` broadcast to the points ``shape``
        and flattened row-major (n their count): the arrays the compiled kernels take."""
        n = int(np.prod(shape))
        frames = np.broadcast_to(np.asarray(self.frame, dtype=float), shape + (3, 3))
        return tuple(  # writeable copies: the kernels see one array type, always
            np.array(np.broadcast_to(np.asarray(a, dtype=float), s).reshape(r), order="C")
            for a, s, r in (
                (self.fn_min, shape, (n,)),
                (self.f_pull, shape, (n,)),
                (frames, shape + (3, 3), (n, 3, 3)),
            )
        )

    def project(self, forces: np.ndarray, contact: np.ndarray) -> np.ndarray:
        """A feasible point near each force (:func:`project_into`); swing legs get 0 (15).

        ``forces (..., n_legs, 3)`` world, ``contact (..., n_legs)`` bool.
        """
        forces = np.asarray(forces, dtype=float)
        shape = np.broadcast_shapes(
            forces.shape[:-1],
            np.shape(contact),
            np.shape(self.frame)[:-2],
            np.shape(self.fn_min),
            np.shape(self.f_pull),
        )
        fn_min, f_pull, frames = self.points(shape)
        flat = np.array(np.broadcast_to(forces, shape + (3,)).reshape(-1, 3), order="C")
        on = np.array(np.broadcast_to(contact, shape).reshape(-1), dtype=bool, order="C")
        out = _project_points(flat, on, frames, self.mu, fn_min, self.fn_max, f_pull)
        return out.reshape(shape + (3,))

    def to_unit(self, forces: np.ndarray) -> np.ndarray:
        """Map world forces ``(..., 3)`` into the normalised box [-1, 1]³ (see ``from_unit``)."""
        local = self._local(np.asarray(forces, dtype=float))
        fn = np.clip(local[..., 2], self.fn_min, self.fn_max)
        cap = self.mu * (fn + self.f_pull)
        a_n = 2.0 * (fn - self.fn_min) / (self.fn_max - self.fn_min) - 1.0
        safe = np.where(cap > 1e-9, cap, 1.0)
        a_t = np.where(cap[..., None] > 1e-9, local[..., :2] / safe[..., None], 0.0)
        return np.clip(np.concatenate([a_t, a_n[..., None]], axis=-1), -1.0, 1.0)

    def from_unit(self, action: np.ndarray) -> np.ndarray:
        """The action map of the ``"grf"`` mode, box [-1, 1]³ → friction pyramid, per foot
        (:func:`from_unit_into`). It maps the box onto the feasible set of (14) one-to-one,
        so every action is a feasible force and every feasible force has one action
        (``to_unit``)."""
        action = np.asarray(action, dtype=float)
        shape = np.broadcast_shapes(
            action.shape[:-1],
            np.shape(self.frame)[:-2],
            np.shape(self.fn_min),
            np.shape(self.f_pull),
        )
        fn_min, f_pull, frames = self.points(shape)
        flat = np.array(np.broadcast_to(action, shape + (3,)).reshape(-1, 3), order="C")
        out = _from_unit_points(flat, frames, self.mu, fn_min, self.fn_max, f_pull)
        return out.reshape(shape + (3,))


# -- (14), (15) on one foot, compiled: every projection and action map of the package -------
@njit(cache=True, nogil=True, inline="always")
def _clip(x, lo, hi):
    return min(max(x, lo), hi)


@njit(cache=True, nogil=True, inline="always")
def project_into(f, frame, mu, fn_min, fn_max, f_pull, out):
    """The feasible force of (14) near ``f (3,)`` (world) into ``out (3,)``.

    In the contact frame ``F = [t₁ t₂ n]``: ``l = Fᵀ f``, ``l_n`` clipped to
    ``[f_n,min, f_max]``, then each ``l_t`` to ``±μ (l_n + f_pull)``; ``out = F l``.
    """
    lx = frame[0, 0] * f[0] + frame[1, 0] * f[1] + frame[2, 0] * f[2]
    ly = frame[0, 1] * f[0] + frame[1, 1] * f[1] + frame[2, 1] * f[2]
    ln = frame[0, 2] * f[0] + frame[1, 2] * f[1] + frame[2, 2] * f[2]
    ln = _clip(ln, fn_min, fn_max)
    cap = mu * (ln + f_pull)
    lx = _clip(lx, -cap, cap)
    ly = _clip(ly, -cap, cap)
    for j in range(3):
        out[j] = frame[j, 0] * lx + frame[j, 1] * ly + frame[j, 2] * ln


@njit(cache=True, nogil=True, inline="always")
def from_unit_into(a, frame, mu, fn_min, fn_max, f_pull, out):
    """The ``"grf"`` action map of one foot, ``a ∈ [-1, 1]³`` (clipped) → world force ``out``:

    f_n = f_n,min + (a_n + 1)/2 · (f_max − f_n,min),   f_t = a_t · μ (f_n + f_pull)
    """
    ax = _clip(a[0], -1.0, 1.0)
    ay = _clip(a[1], -1.0, 1.0)
    az = _clip(a[2], -1.0, 1.0)
    fn = fn_min + 0.5 * (az + 1.0) * (fn_max - fn_min)
    cap = mu * (fn + f_pull)
    lx, ly = ax * cap, ay * cap
    for j in range(3):
        out[j] = frame[j, 0] * lx + frame[j, 1] * ly + frame[j, 2] * fn


@njit(cache=True, nogil=True)
def _project_points(forces, contact, frames, mu, fn_min, fn_max, f_pull):
    out = np.zeros_like(forces)
    for j in range(forces.shape[0]):
        if contact[j]:
            project_into(forces[j], frames[j], mu, fn_min[j], fn_max, f_pull[j], out[j])
    return out


@njit(cache=True, nogil=True)
def _from_unit_points(action, frames, mu, fn_min, fn_max, f_pull):
    out = np.empty_like(action)
    for j in range(action.shape[0]):
        from_unit_into(action[j], frames[j], mu, fn_min[j], fn_max, f_pull[j], out[j])
    return out


@njit(cache=True, nogil=True)
def leg_forces(action, base, scale, S, contact, mu, fn_min, fn_max, f_pull, frames):
    """The env's forces of one control period, every foot in one call: world ``(n, 3)``.

    ``action (n, 3)`` per foot; with ``base (0, 3)`` the forces are the ``"grf"`` map of the
    action (:func:`from_unit_into`), else ``base (n, 3) + scale · S clip(a, −1, 1)`` (a
    residual written in the frame ``S (3, 3)``); then the projection (14) on stance feet
    (:func:`project_into`) and zero on swing feet (15). ``contact (n,)`` bool; ``fn_min``,
    ``f_pull (n,)`` and ``frames (n, 3, 3)`` per foot; ``mu``, ``fn_max`` the robot's.
    """
    n = contact.shape[0]
    out = np.zeros((n, 3))
    f = np.empty(3)
    from_unit = base.shape[0] == 0
    for i in range(n):
        if not contact[i]:
            continue
        if from_unit:
            from_unit_into(action[i], frames[i], mu, fn_min[i], fn_max, f_pull[i], f)
        else:
            ax = _clip(action[i, 0], -1.0, 1.0)
            ay = _clip(action[i, 1], -1.0, 1.0)
            az = _clip(action[i, 2], -1.0, 1.0)
            for j in range(3):
                f[j] = base[i, j] + scale * (S[j, 0] * ax + S[j, 1] * ay + S[j, 2] * az)
        project_into(f, frames[i], mu, fn_min[i], fn_max, f_pull[i], out[i])
    return out


@functools.lru_cache(maxsize=64)
def plane_limits(robot: Robot, surface: Surface) -> ForceLimits:
    """``ForceLimits.of(robot, surface)``, made once per robot and plane (both immutable): the
    flat planner asks for them every step."""
    return ForceLimits.of(robot, surface)
