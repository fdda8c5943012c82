"""Terrain: what the ground looks like under each foot, as an object that answers questions.

A terrain lies on a base :class:`~so3loco.controller.surface.Surface` (the plane the robot
walks on, whose frame S the reference is written in) and raises it by an elevation e(x, y)
along the base normal n. Every query takes world points ``(..., 3)``:

    elevation(p)       e at p's position on the plane                       (...,)
    height(p)          n·(p − origin) − e(p): p's height above the terrain  (...,)
    drape(p)           points on the plane moved onto the terrain: p + e(p) n  (..., 3)
    normals(p)         the terrain's unit normal under p                    (..., 3)
    force_limits(robot, p)   the force limits (14) in each point's contact frame
    peak(p, radius)    the highest e within ``radius`` of p (a collision bound)
    settle(p)          footholds moved off edges and crests to the nearest even ground
                       within 10 cm (:meth:`HeightField.settle`)
    land(p, down)      where a foot reaching from p along the unit ``down`` directions meets
                       the ground: the planner's footholds (13)                (..., 3)
    planes             the faces besides the surface's plane that bound the free space,
                       rows ``(n, d)`` of ``n·x = d``, ``(k, 4)`` (a wall meeting the floor)

:class:`FlatTerrain` is the base plane itself: its answers are the surface's, computed as
the flat planner always has, so a flat world behaves bit for bit as before terrain existed.
On a plane (and over a height field) ``land`` drops the point onto the plane along the
normal whatever ``down`` says, as the flat planner always has. :class:`FloorWall` is the
floor meeting a wall: a foot lands on the face its ray meets first.
:class:`HeightField` is a grid of elevations on the ground, interpolated bilinearly:

    e(x, y) = Σ_corners h_rc (1 − |x − x_c| / Δ)(1 − |y − y_r| / Δ)
    n ∝ (−∂e/∂x, −∂e/∂y, 1)

MuJoCo builds its height field from the same grid (``envs/fidelity/scene.py``) and splits each cell
into two triangles: on the grid points the two agree exactly, inside a cell they differ by at
most a quarter of the cell's twist |h₀₀ − h₀₁ − h₁₀ + h₁₁|.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from .robots import Robot
from .surface import GROUND, WALL, ForceLimits, Surface, contact_frames, plane_limits

__all__ = ["Terrain", "FlatTerrain", "HeightField", "FloorWall"]

# foothold settling (HeightField.settle): candidates on a 2.5 cm grid within 10 cm, nearest
# first; a spot is even when the ground 3 cm around it lies within 1 cm of a plane no steeper
# than a grade of 0.5
_STEP, _REACH, _FOOT, _EVEN, _GRADE = 0.025, 0.1, 0.03, 0.01, 0.5
_grid = _STEP * np.arange(-round(_REACH / _STEP), round(_REACH / _STEP) + 1)
_cand = np.array([(x, y, 0.0) for x in _grid for y in _grid if np.hypot(x, y) <= _REACH + 1e-9])
_CANDIDATES = _cand[np.argsort(np.hypot(_cand[:, 0], _cand[:, 1]), kind="stable")]
_AROUND = np.array([(0, 0, 0), (_FOOT, 0, 0), (-_FOOT, 0, 0), (0, _FOOT, 0), (0, -_FOOT, 0)])


@runtime_checkable
class Terrain(Protocol):
    """What the planner, the simulation and the env ask of the ground (module docstring)."""

    surface: Surface
    relief: bool  # False: the plane itself, every elevation 0 (callers may skip relief work)

    def elevation(self, points: np.ndarray) -> np.ndarray: ...

    def height(self, points: np.ndarray) -> np.ndarray: ...

    def drape(self, points: np.ndarray) -> np.ndarray: ...

    def normals(self, points: np.ndarray) -> np.ndarray: ...

    def force_limits(self, robot: Robot, points: np.ndarray) -> ForceLimits: ...

    def peak(self, point: np.ndarray, radius: float) -> float: ...

    def settle(self, points: np.ndarray) -> np.ndarray: ...

    def land(self, points: np.ndarray, down: np.ndarray) -> np.ndarray: ...

    @property
    def planes(self) -> np.ndarray: ...


_NO_PLANES = np.zeros((0, 4))
_NO_PLANES.setflags(write=False)


@dataclass(frozen=True)
class FlatTerrain:
    """The base plane with no relief."""

    surface: Surface
    relief = False

    def elevation(self, points: np.ndarray) -> np.ndarray:
        return np.zeros(np.shape(points)[:-1])

    def height(self, points: np.ndarray) -> np.ndarray:
        return self.surface.height(points)

    def drape(self, points: np.ndarray) -> np.ndarray:
        return points

    def normals(self, points: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.surface.normal, np.shape(points)).copy()

    def force_limits(self, robot: Robot, points: np.ndarray) -> ForceLimits:
        """One set of limits for every point: the surface's."""
        return plane_limits(robot, self.surface)

    def peak(self, point: np.ndarray, radius: float) -> float:
        return 0.0

    def settle(self, points: np.ndarray) -> np.ndarray:
        return points

    def land(self, points: np.ndarray, down: np.ndarray) -> np.ndarray:
        """The points dropped onto the plane along its normal."""
        return self.surface.project(points)

    @property
    def planes(self) -> np.ndarray:
        return _NO_PLANES


@dataclass(frozen=True)
class HeightField:
    """Elevations ``heights (n_rows, n_cols)`` (m) on the ground, ``heights[r, c]`` at
    ``(x0 + c Δ, y0 + r Δ)``; zero outside the grid (the floor).

    Attributes:
        x0, y0: world position of ``heights[0, 0]`` (m).
        spacing: the grid's Δ (m).
        heights: the elevations; every one ≥ 0 so the floor plane never covers the field.
        name: what the terrain is, for reports ("stairs", "rough", ...).
    """

    x0: float
    y0: float
    spacing: float
    heights: np.ndarray
    name: str = "height field"
    surface: Surface = GROUND
    relief = True
    _max: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        h = np.array(self.heights, dtype=float)
        if h.ndim != 2 or min(h.shape) < 2:
            raise ValueError(f"heights must be (n_rows, n_cols) with both ≥ 2, got {h.shape}")
        if not np.all(np.isfinite(h)) or h.min() < 0.0:
            raise ValueError("heights must be finite and ≥ 0 (the floor is the lowest level)")
        if not self.spacing > 0.0:
            raise ValueError(f"spacing must be > 0, got {self.spacing!r}")
        if self.surface is not GROUND:
            raise ValueError("a HeightField lies on the ground (GROUND)")
        h.setflags(write=False)
        object.__setattr__(self, "heights", h)
        object.__setattr__(self, "_max", float(h.max()))

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the grid (m)."""
        n_rows, n_cols = self.heights.shape
        return (
            self.x0,
            self.x0 + (n_cols - 1) * self.spacing,
            self.y0,
            self.y0 + (n_rows - 1) * self.spacing,
        )

    def _cells(self, points: np.ndarray):
        """Cell indices, fractions within the cell and an inside mask of points' (x, y)."""
        p = np.asarray(points, dtype=float)
        n_rows, n_cols = self.heights.shape
        u = (p[..., 0] - self.x0) / self.spacing
        v = (p[..., 1] - self.y0) / self.spacing
        inside = (u >= 0.0) & (u <= n_cols - 1) & (v >= 0.0) & (v <= n_rows - 1)
        # (np.minimum/np.maximum: np.clip costs ~10x more on arrays this small)
        c = np.minimum(np.maximum(np.floor(u), 0), n_cols - 2).astype(int)
        r = np.minimum(np.maximum(np.floor(v), 0), n_rows - 2).astype(int)
        fu = np.minimum(np.maximum(u - c, 0.0), 1.0)
        fv = np.minimum(np.maximum(v - r, 0.0), 1.0)
        h = self.heights
        corners = (h[r, c], h[r, c + 1], h[r + 1, c], h[r + 1, c + 1])
        return corners, fu, fv, inside

    def _elevation_at(self, x: float, y: float) -> float:
        """:meth:`elevation` of one point in plain floats (a leg controller's 1 kHz query)."""
        n_rows, n_cols = self.heights.shape
        u = (x - self.x0) / self.spacing
        v = (y - self.y0) / self.spacing
        if not (0.0 <= u <= n_cols - 1 and 0.0 <= v <= n_rows - 1):
            return 0.0
        c = min(int(u), n_cols - 2)
        r = min(int(v), n_rows - 2)
        fu, fv = u - c, v - r
        h = self.heights
        return float(
            (h[r, c] * (1 - fu) + h[r, c + 1] * fu) * (1 - fv)
            + (h[r + 1, c] * (1 - fu) + h[r + 1, c + 1] * fu) * fv
        )

    def elevation(self, points: np.ndarray) -> np.ndarray:
        if np.shape(points) == (3,):
            return np.float64(self._elevation_at(float(points[0]), float(points[1])))
        (h00, h01, h10, h11), fu, fv, inside = self._cells(points)
        e = (h00 * (1 - fu) + h01 * fu) * (1 - fv) + (h10 * (1 - fu) + h11 * fu) * fv
        return np.where(inside, e, 0.0)

    def height(self, points: np.ndarray) -> np.ndarray:
        return np.asarray(points, dtype=float)[..., 2] - self.elevation(points)

    def drape(self, points: np.ndarray) -> np.ndarray:
        p = np.array(points, dtype=float)
        p[..., 2] = self.elevation(p)
        return p

    def normals(self, points: np.ndarray) -> np.ndarray:
        (h00, h01, h10, h11), fu, fv, inside = self._cells(points)
        ex = ((h01 - h00) * (1 - fv) + (h11 - h10) * fv) / self.spacing
        ey = ((h10 - h00) * (1 - fu) + (h11 - h01) * fu) / self.spacing
        ex, ey = np.where(inside, ex, 0.0), np.where(inside, ey, 0.0)
        n = np.stack([-ex, -ey, np.ones_like(ex)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def force_limits(self, robot: Robot, points: np.ndarray) -> ForceLimits:
        """Limits in each point's contact frame (its t₁ the ground's x with the normal part
        removed)."""
        return ForceLimits.at_contacts(robot, contact_frames(self.normals(points), GROUND.frame))

    def settle(self, points: np.ndarray) -> np.ndarray:
        """Footholds ``(..., 3)`` moved off edges to the nearest even spot within 10 cm.

        A spot is even when the ground a foot's width (3 cm, δ) around it bends by less than
        1 cm from a plane, ``|e(x+δ) + e(x−δ) − 2e(x)| + |e(y+δ) + e(y−δ) − 2e(y)| < 1 cm``,
        and that plane's grade is at most 0.5, ``|e(x+δ) − e(x−δ)| ≤ 2δ · 0.5`` (and in y): a
        uniform slope a foot can stand on is even; a stair's edge, a slope's crest and the
        middle of the grid's ramp from a tread to the next (a plane of grade 2.4 at a 12 cm
        step, which bends nowhere inside) are not. The candidates
        lie on a 2.5 cm grid, nearest first (the point itself first); a point with no even
        spot stays. Only x and y move (:meth:`drape` sets the height)."""
        p = np.asarray(points, dtype=float)
        spots = p[..., None, :] + _CANDIDATES  # (..., C, 3)
        e = self.elevation(spots[..., None, :] + _AROUND)  # (..., C, 5): centre, ±x, ±y
        bend = np.abs(e[..., 1] + e[..., 2] - 2 * e[..., 0]) + np.abs(
            e[..., 3] + e[..., 4] - 2 * e[..., 0]
        )
        steep = np.maximum(np.abs(e[..., 1] - e[..., 2]), np.abs(e[..., 3] - e[..., 4]))
        even = (bend < _EVEN) & (steep <= 2 * _FOOT * _GRADE)  # (..., C)
        first = np.argmax(even, axis=-1)  # 0 (the point) when none is even
        offset = _CANDIDATES[np.where(np.any(even, axis=-1), first, 0)]
        return p + offset

    def land(self, points: np.ndarray, down: np.ndarray) -> np.ndarray:
        """The points dropped onto the floor, settled off edges and draped onto the relief."""
        return self.drape(self.settle(self.surface.project(points)))

    @property
    def planes(self) -> np.ndarray:
        return _NO_PLANES

    def peak(self, point: np.ndarray, radius: float) -> float:
        """The highest grid elevation within the square of half-side ``radius`` around
        ``point``'s (x, y), widened by one cell (m); 0 off the grid."""
        n_rows, n_cols = self.heights.shape
        x, y = float(point[0]), float(point[1])
        c0 = int(np.floor((x - radius - self.x0) / self.spacing))
        c1 = int(np.ceil((x + radius - self.x0) / self.spacing)) + 1
        r0 = int(np.floor((y - radius - self.y0) / self.spacing))
        r1 = int(np.ceil((y + radius - self.y0) / self.spacing)) + 1
        c0, c1 = max(c0, 0), min(c1, n_cols)
        r0, r1 = max(r0, 0), min(r1, n_rows)
        if c0 >= c1 or r0 >= r1:
            return 0.0
        return float(self.heights[r0:r1, c0:c1].max())


@dataclass(frozen=True)
class FloorWall:
    """The floor (z = 0) meeting a wall, the plane x = ``wall_x`` facing −x, at a right angle.

    The free space is ``z > 0, x < wall_x``; each face carries its own contact frame and
    adhesion: the floor's is the ground's (no pull), the wall's that of section V-C's wall
    (t₁ up, n = −x, pulling with ``f_pull``). A query answers with the face nearer the point:

        height(p)  = min(p_z, wall_x − p_x)          (the distance to the ground)
        land(p, d) = p + t* d,  t* = min over faces j with n_j·d < 0 of (n_j·(o_j − p)) / (n_j·d)

    (the ray from p along d meets the nearer face first; a point whose ray meets neither
    drops onto its nearer face). Elevations are the floor's, 0: the wall is a face, not a
    relief, so ``relief`` is False and a height scan sees the floor.
    """

    wall_x: float
    f_pull: float = WALL.f_pull
    name: str = "floor to wall"
    surface: Surface = GROUND
    relief = False

    def __post_init__(self) -> None:
        if not (isinstance(self.wall_x, (int, float)) and np.isfinite(self.wall_x)):
            raise ValueError(f"wall_x must be a finite number (m), got {self.wall_x!r}")
        if not (np.isfinite(self.f_pull) and self.f_pull >= 0.0):
            raise ValueError(f"f_pull must be a finite force ≥ 0 (N), got {self.f_pull!r}")
        if self.surface is not GROUND:
            raise ValueError("a FloorWall stands on the ground (GROUND)")

    @property
    def wall_frame(self) -> np.ndarray:
        """``[t₁ t₂ n]`` of the wall: section V-C's (up, +y, −x), moved to ``wall_x``."""
        return WALL.frame

    def on_wall(self, points: np.ndarray) -> np.ndarray:
        """Whether each of ``points (..., 3)`` is nearer the wall than the floor ``(...)``."""
        p = np.asarray(points, dtype=float)
        return self.wall_x - p[..., 0] < p[..., 2]

    def elevation(self, points: np.ndarray) -> np.ndarray:
        return np.zeros(np.shape(points)[:-1])

    def height(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, dtype=float)
        return np.minimum(p[..., 2], self.wall_x - p[..., 0])

    def drape(self, points: np.ndarray) -> np.ndarray:
        return points

    def settle(self, points: np.ndarray) -> np.ndarray:
        return points

    def normals(self, points: np.ndarray) -> np.ndarray:
        wall = self.on_wall(points)[..., None]
        return np.where(wall, WALL.normal, GROUND.normal)

    def force_limits(self, robot: Robot, points: np.ndarray) -> ForceLimits:
        """Per point, the limits of the face it lies on: the floor's, or the wall's with
        adhesion."""
        wall = self.on_wall(points)
        frames = np.where(wall[..., None, None], self.wall_frame, GROUND.frame)
        return ForceLimits.at_contacts(robot, frames, np.where(wall, self.f_pull, 0.0))

    def land(self, points: np.ndarray, down: np.ndarray) -> np.ndarray:
        """Where rays from ``points`` along ``down (..., 3)`` meet the ground (class docstring)."""
        p = np.asarray(points, dtype=float)
        d = np.broadcast_to(np.asarray(down, dtype=float), p.shape)
        big = np.inf
        # floor: n = +z through 0; wall: n = −x through wall_x
        to_floor = np.where(d[..., 2] < -1e-9, -p[..., 2] / np.minimum(d[..., 2], -1e-9), big)
        to_wall = np.where(
            d[..., 0] > 1e-9, (self.wall_x - p[..., 0]) / np.maximum(d[..., 0], 1e-9), big
        )
        t = np.minimum(to_floor, to_wall)
        hit = p + np.where(np.isfinite(t), t, 0.0)[..., None] * d
        # no face ahead of the ray: the nearer face's foot of the perpendicular
        nearer = np.where(
            self.on_wall(p)[..., None],
            np.stack([np.full(p.shape[:-1], self.wall_x), p[..., 1], p[..., 2]], axis=-1),
            np.stack([p[..., 0], p[..., 1], np.zeros(p.shape[:-1])], axis=-1),
        )
        out = np.where(np.isfinite(t)[..., None], hit, nearer)
        # exactly on its face (rounding would leave it a hair off)
        on_wall = to_wall <= to_floor
        out[..., 0] = np.where(np.isfinite(t) & on_wall, self.wall_x, out[..., 0])
        out[..., 2] = np.where(np.isfinite(t) & ~on_wall, 0.0, out[..., 2])
        return out

    @property
    def planes(self) -> np.ndarray:
        """The wall's face, ``−x = −wall_x``."""
        return np.array([[-1.0, 0.0, 0.0, -float(self.wall_x)]])

    def peak(self, point: np.ndarray, radius: float) -> float:
        return 0.0
