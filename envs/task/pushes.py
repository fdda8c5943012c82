"""Random pushes on the trunk: a force at the COM, or at an offset point, which adds a torque.

Every ``interval`` seconds a push starts, lasting ``duration`` seconds: a force of uniform
magnitude in ``force_range`` along a uniformly random direction. With ``offset`` d > 0 the
force acts at a random point at distance d from the COM, fixed in the body when the push
starts, so the trunk also gets the torque ``τ = (R r) × f`` (world; R and r of the push's
onset, held while it lasts). Pushes at the COM (d = 0) never tilt a trunk far; torque pushes
are what separates orientation controllers (``so3loco bench controllers``).

The wrench is ``(6,)``: world force, then world torque about the COM.
"""

from __future__ import annotations

import numpy as np

from ..arguments import check_number, check_range

__all__ = ["PushSchedule"]


MAX_PUSH = 1e5
"""N, the largest push taken (ten tonnes-force: beyond any robot here; a push of 1e300 N made
every episode end "nonfinite")."""
MAX_PUSH_OFFSET = 10.0
"""m, the farthest from the COM a push may act."""


class PushSchedule:
    """Immutable settings plus the current push; :meth:`reset` starts an episode's schedule."""

    def __init__(
        self,
        force_range: tuple[float, float] | None,
        interval: float,
        duration: float,
        offset: float = 0.0,
    ):
        if force_range is not None:
            force_range = check_range("push_force", force_range, minimum=0.0, maximum=MAX_PUSH)
        interval = check_number("push_interval", interval, minimum=0.0, exclusive_minimum=True)
        duration = check_number("push_duration", duration, minimum=0.0)
        if duration > interval:
            raise ValueError(
                f"need push_duration <= push_interval, got {duration!r} > {interval!r}"
            )
        offset = check_number("push_offset", offset, minimum=0.0, maximum=MAX_PUSH_OFFSET)
        self.force_range = force_range
        self.interval = float(interval)
        self.duration = float(duration)
        self.offset = float(offset)
        self.reset()

    def reset(self) -> None:
        self.wrench = np.zeros(6)
        self._next = self.interval
        self._end = 0.0

    def update(self, t: float, rng: np.random.Generator, R: np.ndarray) -> np.ndarray:
        """The wrench acting over the period that starts at ``t`` (body orientation ``R``)."""
        if self.force_range is None:
            return self.wrench
        if t >= self._next - 1e-9:
            direction = rng.normal(size=3)
            direction /= max(np.linalg.norm(direction), 1e-9)
            force = direction * rng.uniform(*self.force_range)
            torque = np.zeros(3)
            if self.offset > 0:  # drawn only then: COM pushes keep their random stream
                point = rng.normal(size=3)
                point *= self.offset / max(np.linalg.norm(point), 1e-9)
                torque = np.cross(R @ point, force)
            self.wrench = np.concatenate([force, torque])
            self._end = t + self.duration
            self._next += self.interval
        if t >= self._end - 1e-9:
            self.wrench = np.zeros(6)
        return self.wrench
