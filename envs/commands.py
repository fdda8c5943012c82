"""Where an episode's commands come from, and what a command must satisfy.

A command is ``(v_x, v_y, yaw rate)`` in the surface frame (``Command``, with the body
height). :class:`CommandSource` gives the one a reset starts with: the fixed command, or one
drawn uniformly from the ranges; with ``every`` > 0 a new one is drawn every that many control
periods of an episode. A gait that never lifts a foot can only hold still: its ranges are
zero and any other command is refused, wherever it comes from (the ``command`` argument,
``reset(options={"command": ...})`` or ``set_command``).
"""

from __future__ import annotations

import numpy as np

from so3loco.controller import Command

__all__ = ["CommandSource"]


class CommandSource:
    """The commands of an env (module docstring).

    Args:
        gait_name, standing: the gait's name, and whether it never lifts a foot.
        fixed: a fixed ``(v_x, v_y, yaw rate)``, or None to sample.
        ranges: ``((vx_min, vx_max), (vy_min, vy_max), (yaw_min, yaw_max))``.
        every: control periods between resamples (0: once per episode).
    """

    def __init__(
        self,
        gait_name: str,
        standing: bool,
        fixed: tuple[float, float, float] | None,
        ranges: tuple[tuple[float, float], ...],
        every: int = 0,
    ):
        self.gait_name = gait_name
        self.standing = standing
        self.fixed = None if fixed is None else self.check(fixed)
        self.ranges = ((0.0, 0.0),) * 3 if standing else tuple(ranges)
        self.every = every

    def check(self, command) -> tuple[float, float, float]:
        """``command`` as three floats; ``ValueError`` if the gait cannot follow it."""
        vx, vy, yaw = (float(c) for c in command)
        if self.standing and (vx, vy, yaw) != (0.0, 0.0, 0.0):
            raise ValueError(
                f"gait {self.gait_name!r} never lifts a foot, so its command must be "
                f"(0, 0, 0), got {tuple(np.asarray(command, dtype=float).tolist())!r}"
            )
        return vx, vy, yaw

    def sample(self, rng: np.random.Generator, height: float) -> Command:
        """The fixed command, or one drawn from the ranges (v_x, then v_y, then yaw rate)."""
        if self.fixed is not None:
            vx, vy, yaw = self.fixed
        else:
            vx = rng.uniform(*self.ranges[0])
            vy = rng.uniform(*self.ranges[1])
            yaw = rng.uniform(*self.ranges[2])
        return Command(float(vx), float(vy), float(yaw), height)

    def due(self, steps: int) -> bool:
        """Whether a new command is drawn after ``steps`` control periods of an episode."""
        return self.every > 0 and steps % self.every == 0
