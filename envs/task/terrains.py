"""Procedural terrains: seeded height fields with a difficulty level, as data.

Each kind is a :class:`TerrainKind`: a function from a generator and a difficulty
``d = level / (TERRAIN_LEVELS − 1)`` in [0, 1] to elevations on the course grid. The course
runs along +x from the start (x = 0): a flat start zone up to x = 1 m, the relief to
x = 25 m (20 s at 1.2 m/s), flat again to the grid's end, and ±2 m across. Every elevation
is ≥ 0 (slopes and stairs go up, then back down), so the floor plane under the grid is the
lowest level.

| kind    | relief at difficulty d                                                         |
|---------|--------------------------------------------------------------------------------|
| flat    | none: the plane, exactly as without terrain                                    |
| rough   | random heights in [0, 2a], a = 0.01 + 0.04 d m, on 0.15 m cells, interpolated   |
| slopes  | hills: up 3 m at grade 0.05 + 0.30 d, a 1 m top, down 3 m, 1 m flat (±20 %)     |
| stairs  | 6 steps up of 0.02 + 0.10 d m (±10 %), 0.3 m treads, a 1.2 m landing, 6 down     |
| mixed   | 8 m sections of rough, one hill or one flight of stairs, in random order        |
| floor_to_wall | the floor meeting a wall ``WALL_DISTANCE`` (1 m) ahead of the start, at a |
|         | right angle (:class:`~so3loco.controller.terrain.FloorWall`); no level          |

``make_terrain(name, level, rng)`` returns a :class:`~so3loco.controller.terrain.Terrain`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from so3loco.controller import GROUND, Surface
from so3loco.controller.planner.maneuvers import WALL_DISTANCE
from so3loco.controller.terrain import FlatTerrain, FloorWall, HeightField, Terrain

__all__ = ["TERRAINS", "TERRAIN_LEVELS", "TerrainKind", "make_terrain", "COURSE"]

TERRAIN_LEVELS = 10
"""Levels 0 … 9; level ℓ has difficulty ℓ / 9."""


@dataclass(frozen=True)
class Course:
    """The grid every height field is built on (m)."""

    x_min: float = -1.5
    x_max: float = 27.0
    half_width: float = 2.0
    spacing: float = 0.05
    relief_start: float = 1.0
    relief_end: float = 25.0

    @property
    def xs(self) -> np.ndarray:
        return self.x_min + self.spacing * np.arange(
            int(round((self.x_max - self.x_min) / self.spacing)) + 1
        )

    @property
    def ys(self) -> np.ndarray:
        n = int(round(2 * self.half_width / self.spacing)) + 1
        return -self.half_width + self.spacing * np.arange(n)


COURSE = Course()


@dataclass(frozen=True)
class TerrainKind:
    """A terrain generator: ``relief(rng, d, xs, ys, start, end) -> heights (len(ys),
    len(xs))``, with the relief between x = start and x = end (it starts and ends on the
    floor there), or None for the flat plane; or ``faces()``, a terrain of faces the same at
    every level (the floor meeting a wall)."""

    name: str
    relief: Callable[..., np.ndarray] | None
    faces: Callable[[], Terrain] | None = None


def _rough(rng, d, xs, ys, start, end):
    amplitude = 0.01 + 0.04 * d
    cell = 0.15
    cx = np.arange(xs[0], xs[-1] + cell, cell)
    cy = np.arange(ys[0], ys[-1] + cell, cell)
    coarse = rng.uniform(0.0, 2.0 * amplitude, (len(cy), len(cx)))
    coarse = HeightField(float(cx[0]), float(cy[0]), cell, coarse)
    X, Y = np.meshgrid(xs, ys)
    h = coarse.elevation(np.stack([X, Y, np.zeros_like(X)], axis=-1))
    # ramped in and out over 0.5 m, so the floor meets the rough ground without a step
    window = np.minimum(np.clip((xs - start) / 0.5, 0.0, 1.0), np.clip((end - xs) / 0.5, 0, 1))
    return h * window[None, :]


def _hill_profile(rng, d, xs, start, end):
    grade = 0.05 + 0.30 * d
    h = np.zeros_like(xs)
    x = start
    while True:
        up, top, down, flat = (rng.uniform(0.8, 1.2) * s for s in (3.0, 1.0, 3.0, 1.0))
        if x + up + top + down > end:
            return h
        rise = (xs - x) / up
        fall = (x + up + top + down - xs) / down
        h = np.maximum(h, grade * up * np.clip(np.minimum(rise, np.minimum(fall, 1.0)), 0, 1))
        x += up + top + down + flat


def _stair_profile(rng, d, xs, start, end):
    step, tread, n, landing = 0.02 + 0.10 * d, 0.3, 6, 1.2
    edges, levels = [], []
    x = start
    while x + 2 * (n - 1) * tread + landing <= end:
        up = np.cumsum(step * rng.uniform(0.9, 1.1, n))
        top = x + (n - 1) * tread + landing  # the first step down
        edges += [x + j * tread for j in range(n)] + [top + j * tread for j in range(n)]
        levels += list(up) + list(up[::-1][1:]) + [0.0]
        x = top + (n - 1) * tread + landing
    if not edges:
        return np.zeros_like(xs)
    idx = np.searchsorted(np.array(edges), xs, side="right") - 1
    return np.where(idx >= 0, np.array(levels)[np.maximum(idx, 0)], 0.0)


def _along_x(profile):
    def relief(rng, d, xs, ys, start, end):
        return np.broadcast_to(profile(rng, d, xs, start, end), (len(ys), len(xs))).copy()

    return relief


_MIXED_SECTION = 8.0  # m: one hill or one flight of stairs, floor to floor


def _mixed(rng, d, xs, ys, start, end):
    kinds = (_rough, _along_x(_hill_profile), _along_x(_stair_profile))
    h = np.zeros((len(ys), len(xs)))
    for a in np.arange(start, end - 1e-9, _MIXED_SECTION):
        b = min(a + _MIXED_SECTION, end)
        part = kinds[int(rng.integers(len(kinds)))](rng, d, xs, ys, a, b)
        cols = (xs >= a) & (xs < b)
        h[:, cols] = part[:, cols]
    return h


TERRAINS: dict[str, TerrainKind] = {
    kind.name: kind
    for kind in (
        TerrainKind("flat", None),
        TerrainKind("rough", _rough),
        TerrainKind("slopes", _along_x(_hill_profile)),
        TerrainKind("stairs", _along_x(_stair_profile)),
        TerrainKind("mixed", _mixed),
        TerrainKind("floor_to_wall", None, lambda: FloorWall(WALL_DISTANCE)),
    )
}
"""Every terrain ``terrain=`` takes, by name (module docstring)."""


def make_terrain(
    name: str, level: int, rng: np.random.Generator, surface: Surface = GROUND
) -> Terrain:
    """The terrain ``name`` of ``TERRAINS`` at ``level`` (0 … 9), drawn from ``rng``.

    The flat terrain is ``surface`` itself and draws nothing from ``rng``; every other kind
    lies on the ground.
    """
    if name not in TERRAINS:
        raise ValueError(f"unknown terrain {name!r}; valid terrains: {list(TERRAINS)}")
    if isinstance(level, bool) or not isinstance(level, (int, np.integer)):
        raise TypeError(f"terrain_level must be an int in 0..{TERRAIN_LEVELS - 1}, got {level!r}")
    if not 0 <= level < TERRAIN_LEVELS:
        raise ValueError(f"terrain_level must be in 0..{TERRAIN_LEVELS - 1}, got {level}")
    kind = TERRAINS[name]
    if kind.relief is None and kind.faces is None:
        return FlatTerrain(surface)
    if surface is not GROUND:
        raise ValueError(f"terrain {name!r} lies on the ground: it needs surface='ground'")
    if kind.faces is not None:
        return kind.faces()
    xs, ys = COURSE.xs, COURSE.ys
    d = level / (TERRAIN_LEVELS - 1)
    heights = kind.relief(rng, d, xs, ys, COURSE.relief_start, COURSE.relief_end)
    return HeightField(float(xs[0]), float(ys[0]), COURSE.spacing, np.maximum(heights, 0.0), name)
