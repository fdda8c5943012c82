"""The starting state of an episode, sampled or set through ``reset(options=...)``.

Sampled: standing at the nominal height over the surface origin (1 m up on the wall), with
uniform noise of ±1 cm in position, ±0.02 rad in orientation and ±0.05 in the body-frame
angular velocity and the world velocity. ``options`` replaces parts of it:

| key                | value                                  | meaning                          |
|--------------------|----------------------------------------|----------------------------------|
| "orientation"      | (3,) rotation vector or (3, 3) matrix | body orientation in the surface  |
|                    |                                        | frame: R₀ = S · R (no noise)     |
| "angular_velocity" | (3,) rad/s                             | body-frame angular velocity      |
| "velocity"         | (3,) m/s                               | COM velocity, surface frame      |
| "command"          | (v_x, v_y, yaw rate)                   | this episode's command           |

The noise is drawn in every case, so the rest of the episode's random stream does not
depend on which options are given. The reference heading starts at 0 whatever the start
orientation: a tilted or turned start is a recovery to the surface frame.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from so3loco.controller import BodyState, Surface, so3

__all__ = ["START_OPTIONS", "StartOptions", "parse_start_options", "sample_start"]

START_OPTIONS = ("orientation", "angular_velocity", "velocity", "command")


class StartOptions:
    """Validated start options: each None where not given."""

    def __init__(self, orientation=None, angular_velocity=None, velocity=None, command=None):
        self.orientation = orientation
        self.angular_velocity = angular_velocity
        self.velocity = velocity
        self.command = command


BOUNDS = {"orientation": 2 * np.pi}
"""The largest magnitude of a vector option: a rotation vector beyond a full turn is refused
(``(1e300, 0, 0)`` would give NaN observations)."""


def _vector(name: str, value, n: int = 3) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"reset option {name!r} must be {n} finite numbers, got {value!r}"
        ) from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"reset option {name!r} must be {n} finite numbers, got {value!r}")
    bound = BOUNDS.get(name)
    if bound is not None and np.linalg.norm(arr) > bound:
        raise ValueError(f"reset option {name!r} must have a norm <= {bound:g}, got {value!r}")
    return arr


def parse_start_options(options: dict[str, Any] | None) -> StartOptions:
    """Check ``options`` (``ValueError`` naming a bad key or value) into :class:`StartOptions`."""
    if options is None:
        return StartOptions()
    if not isinstance(options, dict):
        raise ValueError(f"reset options must be a dict, got {type(options).__name__}")
    unknown = sorted(set(options) - set(START_OPTIONS))
    if unknown:
        raise ValueError(f"unknown reset options {unknown}; valid: {list(START_OPTIONS)}")
    out = StartOptions()
    if options.get("orientation") is not None:
        value = options["orientation"]
        arr = np.asarray(value, dtype=float) if np.ndim(value) == 2 else None
        if arr is not None:
            if (
                arr.shape != (3, 3)
                or not np.all(np.isfinite(arr))
                or not np.allclose(arr.T @ arr, np.eye(3), atol=1e-6)
                or np.linalg.det(arr) <= 0.0
            ):
                raise ValueError(
                    f"reset option 'orientation' as a matrix must be a 3x3 rotation (orthonormal, "
                    f"det +1), got {value!r}"
                )
            out.orientation = arr
        else:
            out.orientation = so3.exp(_vector("orientation", value))
    for key in ("angular_velocity", "velocity", "command"):
        if options.get(key) is not None:
            setattr(out, key, _vector(key, options[key]))
    return out


def sample_start(
    rng: np.random.Generator,
    surface: Surface,
    start: np.ndarray,
    options: StartOptions,
) -> BodyState:
    """The body's start at the nominal point ``start (3,)``, noise drawn, options applied."""
    S = surface.frame
    R0 = S @ so3.exp(rng.uniform(-0.02, 0.02, 3))
    p0 = start + rng.uniform(-0.01, 0.01, 3)
    w0 = rng.uniform(-0.05, 0.05, 3)
    v0 = rng.uniform(-0.05, 0.05, 3)
    if options.orientation is not None:
        R0 = S @ options.orientation
    if options.angular_velocity is not None:
        w0 = options.angular_velocity
    if options.velocity is not None:
        v0 = S @ options.velocity
    return BodyState(R0, w0, p0, v0)
