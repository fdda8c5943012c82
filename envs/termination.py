"""When an episode ends: the fall reasons, checked in this order.

* ``"nonfinite"``: a state entry is not finite.
* ``"height_low"``: the COM is closer to the ground (the surface, or the terrain's relief
  under the COM) than 0.4 of the nominal height h.
* ``"detached"``: the COM is farther from the ground than the reference point is, by more
  than a leg's length (off the surface: a wall robot that let go).
* ``"tilted"``: the body's up axis is more than 60° from the desired one (R_d's third column,
  the surface normal except during a maneuver).
* ``"floor"``: the COM is below 0.4 h above the floor (z = 0); on the ground this is
  ``"height_low"``, on a wall it is a robot that slid down to the floor.
"""

from __future__ import annotations

import numpy as np

from so3loco.controller import BodyState
from so3loco.controller.terrain import Terrain

__all__ = ["FALL_REASONS", "fall_reason"]

FALL_REASONS = ("nonfinite", "height_low", "detached", "tilted", "floor")
"""Every value ``info["fall_reason"]`` takes (module docstring)."""

LOW = 0.4
"""The fall heights, as a fraction of the nominal height h."""

COS_TILT = float(np.cos(np.deg2rad(60.0)))
"""cos 60°: the body's up axis farther than this from the desired one is tilted."""


def fall_reason(
    state: BodyState,
    terrain: Terrain,
    height: float,
    reference_point: np.ndarray,
    leg_length: float,
    R_d: np.ndarray,
) -> str | None:
    """The first fall reason that holds for ``state`` (module docstring), or None.

    ``height``: the nominal COM height h; ``reference_point (3,)``: where the reference puts
    the COM now, over the surface plane (a terrain-aware reference rides the relief above it);
    ``R_d (3, 3)``: the desired orientation; ``terrain``: the ground (``.height``, ``.surface``).
    """
    s = state
    if not (
        np.isfinite(s.R).all()
        and np.isfinite(s.w).all()
        and np.isfinite(s.p).all()
        and np.isfinite(s.v).all()
    ):
        return "nonfinite"
    h = float(terrain.height(s.p))
    if h < LOW * height:
        return "height_low"
    # the reference rides the relief at its commanded height over the surface plane
    if h - float(terrain.surface.height(reference_point)) > leg_length:
        return "detached"
    if s.R[:, 2] @ R_d[:, 2] < COS_TILT:
        return "tilted"
    if s.p[2] < LOW * height:
        return "floor"
    return None
