"""Where an episode's commands come from, and what a command must satisfy.

A command is ``(v_x, v_y, yaw rate)`` in the surface frame (``Command``, with the body
height). :class:`CommandSource` gives the one a reset starts with: the fixed command, or one
drawn uniformly from the ranges; with ``every`` > 0 a new one is drawn every that many control
periods of an episode. A command outside the ranges in force (the robot's documented ones,
or the env's ``vx_range``/``vy_range``/``yaw_rate_range``) is refused, wherever it comes
from (the ``command`` argument, ``reset(options={"command": ...})`` or ``set_command``),
naming the range and the argument that widens it. A gait that never lifts a foot can only
hold still: its ranges are zero and any other command is refused.

The ranges themselves are bounded by what the gait can step (:func:`speed_limits`): a
stance foot stays put while its hip moves ``v T_stance``, within the leg's span ``2 ℓ``, so
``|v| ≤ 2 ℓ / T_stance``, and a turn moves the farthest hip ``ψ̇ r T_stance``, so
``|ψ̇| ≤ 2 ℓ / (r T_stance)``.
"""

from __future__ import annotations

import numpy as np

from so3loco.controller import Command

__all__ = ["CommandSource", "speed_limits", "RANGE_ARGUMENTS"]

RANGE_ARGUMENTS = ("vx_range", "vy_range", "yaw_rate_range")
"""The env arguments that set the command ranges, in the command's order."""
_UNITS = ("m/s", "m/s", "rad/s")


def speed_limits(robot, gait) -> tuple[float, float, float]:
    """The largest ``|v_x|, |v_y|`` (m/s) and ``|ψ̇|`` (rad/s) ``gait`` can step on ``robot``
    (module docstring); infinite for a gait that never lifts a foot (it takes zeros only)."""
    if gait.t_swing <= 0.0:
        return (np.inf, np.inf, np.inf)
    v = 2.0 * robot.leg_length / gait.t_stance
    r = float(np.max(np.hypot(robot.hip_array[:, 0], robot.hip_array[:, 1])))
    return (v, v, v / max(r, 1e-6))


class CommandSource:
    """The commands of an env (module docstring).

    Args:
        gait_name, standing: the gait's name, and whether it never lifts a foot.
        fixed: a fixed ``(v_x, v_y, yaw rate)``, or None to sample.
        ranges: ``((vx_min, vx_max), (vy_min, vy_max), (yaw_min, yaw_max))``.
        every: control periods between resamples (0: once per episode).
        owner: whose ranges they are, for the messages (e.g. ``"the quadruped's"``).
    """

    def __init__(
        self,
        gait_name: str,
        standing: bool,
        fixed: tuple[float, float, float] | None,
        ranges: tuple[tuple[float, float], ...],
        every: int = 0,
        owner: str = "the robot's",
    ):
        self.gait_name = gait_name
        self.standing = standing
        self.ranges = ((0.0, 0.0),) * 3 if standing else tuple(ranges)
        self.owner = owner
        self.fixed = None if fixed is None else self.check(fixed)
        self.every = every

    def check(self, command) -> tuple[float, float, float]:
        """``command`` as three floats; ``ValueError`` if the gait cannot follow it."""
        vx, vy, yaw = (float(c) for c in command)
        if self.standing and (vx, vy, yaw) != (0.0, 0.0, 0.0):
            raise ValueError(
                f"gait {self.gait_name!r} never lifts a foot, so its command must be "
                f"(0, 0, 0), got {tuple(np.asarray(command, dtype=float).tolist())!r}"
            )
        if not self.standing:
            for value, (lo, hi), name, unit in zip(
                (vx, vy, yaw), self.ranges, RANGE_ARGUMENTS, _UNITS, strict=True
            ):
                if not lo <= value <= hi:
                    what = name.removesuffix("_range")
                    raise ValueError(
                        f"command {what} = {value:g} {unit} is outside {self.owner} range "
                        f"[{lo:g}, {hi:g}] {unit}; widen it with {name}=(min, max) (the "
                        f"command line: --{name.replace('_', '-')} MIN,MAX)"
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
