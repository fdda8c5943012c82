"""When an episode ends: the fall reasons, checked in this order.

* ``"nonfinite"``: a state entry is not finite.
* ``"height_low"``: the COM is closer to the ground (the surface, or the terrain's relief
  under the COM) than 0.4 of the nominal height h, or of the reference point's height
  above the surface where that is lower (a flip's crouch and landing go down to 0.4 h
  themselves: a push there is not a fall until the trunk is near the ground).
* ``"detached"``: the COM is farther from the ground than the reference point is, by more
  than a leg's length (off the surface: a wall robot that let go).
* ``"tilted"``: the body's up axis is more than 60° from the desired one (R_d's third column,
  the surface normal except during a maneuver).
* ``"floor"``: the COM is below the same height above the floor (z = 0); on the ground
  this is ``"height_low"``, on a wall it is a robot that slid down to the floor.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from so3loco.controller import BodyState
from so3loco.controller.terrain import Terrain

__all__ = ["FALL_REASONS", "fall_index", "fall_reason"]

FALL_REASONS = ("nonfinite", "height_low", "detached", "tilted", "floor")
"""Every value ``info["fall_reason"]`` takes (module docstring)."""

LOW = 0.4
"""The fall heights, as a fraction of the nominal height h."""

COS_TILT = float(np.cos(np.deg2rad(60.0)))
"""cos 60°: the body's up axis farther than this from the desired one is tilted."""


@njit(cache=True, nogil=True, inline="always")
def fall_index(R, w, p, v, R_d, h, h_ref, height, leg_length):
    """The index in :data:`FALL_REASONS` of the first fall reason that holds for the state
    ``(R (3, 3), w, p, v)``, or −1 (module docstring).

    ``h``: the COM's height above the ground under it; ``h_ref``: the reference point's above
    the surface plane; ``height``: the nominal COM height h; ``R_d (3, 3)``: the desired
    orientation.
    """
    for a in (R.ravel(), w, p, v):
        for x in a:
            if not math.isfinite(x):
                return 0
    low = LOW * min(height, h_ref)
    if h < low:
        return 1
    if h - h_ref > leg_length:  # the reference rides the relief at its height over the plane
        return 2
    if R[0, 2] * R_d[0, 2] + R[1, 2] * R_d[1, 2] + R[2, 2] * R_d[2, 2] < COS_TILT:
        return 3
    if p[2] < low:
        return 4
    return -1


def fall_reason(
    state: BodyState,
    terrain: Terrain,
    height: float,
    reference_point: np.ndarray,
    leg_length: float,
    R_d: np.ndarray,
) -> str | None:
    """The first fall reason that holds for ``state`` (:func:`fall_index`), or None.

    ``reference_point (3,)``: where the reference puts the COM now; ``terrain``: the ground
    (``.height``, ``.surface``).
    """
    f64 = np.ascontiguousarray
    R, w, p, v = (f64(a, dtype=float) for a in (state.R, state.w, state.p, state.v))
    with np.errstate(invalid="ignore"):
        h = float(terrain.height(p))
    h_ref = float(terrain.surface.height(reference_point))
    i = fall_index(R, w, p, v, f64(R_d, dtype=float), h, h_ref, height, leg_length)
    return None if i < 0 else FALL_REASONS[i]
