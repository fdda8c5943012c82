"""Gaits as data: per-leg phase offsets with stance and swing times.

Leg ``i`` is in stance at time ``t`` when ``frac(t / T + offset_i) < T_stance / T`` with the
cycle ``T = T_stance + T_swing``. The contact schedule over the horizon is this test at
``t + k Δt``. A gait with ``t_swing = 0`` stands. Timing is counted in integer ticks of
``tick`` (1 ms) so that schedule boundaries never depend on float round-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..robots import Robot

__all__ = ["Gait", "GAITS", "DEFAULT_GAIT", "WALL_GAITS", "gaits_for", "get_gait"]

_TICK = 1e-3


@dataclass(frozen=True)
class Gait:
    """A periodic contact schedule.

    Attributes:
        name: identifier, unique per robot.
        t_stance: stance time of every leg (s).
        t_swing: swing time of every leg (s); 0 means the legs never lift.
        offsets: per-leg phase offsets in [0, 1), one per leg of the robot.
        force_reference: the controllers' default u_d on this gait, "weight" or "zero"
            (:class:`~so3loco.controller.mpc.nmpc.NMPCConfig`); see ``PACE`` below.
    """

    name: str
    t_stance: float
    t_swing: float
    offsets: tuple[float, ...]
    force_reference: str = "weight"

    def __post_init__(self) -> None:
        for name, value, low in (("t_stance", self.t_stance, 0.0), ("t_swing", self.t_swing, 0.0)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= low):
                raise ValueError(
                    f"gait {self.name!r}: {name} must be a finite time >= 0 s, got {value!r}"
                )
        if self.t_stance <= 0.0:
            raise ValueError(f"gait {self.name!r}: t_stance must be > 0 s, got {self.t_stance!r}")
        offsets = np.asarray(self.offsets, dtype=float)
        if offsets.ndim != 1 or not offsets.size or not np.all((offsets >= 0) & (offsets < 1)):
            raise ValueError(
                f"gait {self.name!r}: offsets must be one phase in [0, 1) per leg, got "
                f"{self.offsets!r}"
            )
        # the schedule in whole ticks, as contact() and time_to_touchdown() read it
        period = round(self.period / _TICK)
        shift = np.round(np.asarray(self.offsets, dtype=float) * period).astype(np.int64)
        shift.setflags(write=False)
        stance = round(self.t_stance / _TICK)
        object.__setattr__(self, "_ticks", (period, stance, shift))
        # the stance flags at each tick of one cycle, (period, n_legs): contact() looks them up
        table = np.mod(np.arange(max(period, 1))[:, None] + shift[None, :], max(period, 1)) < stance
        table.setflags(write=False)
        object.__setattr__(self, "_cycle", table)

    @property
    def period(self) -> float:
        return self.t_stance + self.t_swing

    @property
    def n_legs(self) -> int:
        return len(self.offsets)

    def contact(self, times: np.ndarray) -> np.ndarray:
        """Stance flags for each time and leg: ``(T,) -> (T, n_legs)`` bool."""
        times = np.asarray(times, dtype=float)
        if times.ndim == 0:
            times = times[None]
        if self.t_swing <= 0.0:
            return np.ones((times.size, self.n_legs), dtype=bool)
        ticks = np.rint(times / _TICK).astype(np.int64)  # np.round's half-to-even, as a ufunc
        return self._cycle[np.mod(ticks, self._ticks[0])]

    def contact_at(self, t: float) -> np.ndarray:
        """Stance flags at one time ``t``, ``(n_legs,)`` bool: ``contact([t])[0]``."""
        if self.t_swing <= 0.0:
            return np.ones(self.n_legs, dtype=bool)
        return self._cycle[round(t / _TICK) % self._ticks[0]].copy()

    def windows(self, horizon: int, dt: float, limit: int = 64) -> np.ndarray:
        """The distinct contact schedules a plan of ``horizon`` steps of ``dt`` sees when it
        starts at a multiple of ``dt`` (as the envs' plans do): ``(S, horizon, n_legs)``
        bool, in the order they first come, at most ``limit`` of them. The schedule at ``t``
        repeats once ``t`` has run through a whole number of cycles and of periods."""
        period = self._ticks[0] if self.t_swing > 0.0 else 1
        step = max(int(round(dt / _TICK)), 1)
        starts = period // np.gcd(period, step)  # the starts until the two line up again
        steps = dt * np.arange(horizon)
        seen: dict[bytes, np.ndarray] = {}
        for j in range(starts):
            window = self.contact(j * dt + steps)
            seen.setdefault(window.tobytes(), window)
            if len(seen) >= limit:
                break
        return np.stack(list(seen.values()))

    def time_to_touchdown(self, t: float) -> np.ndarray:
        """Seconds until each leg's next stance begins (0 for a leg in stance), ``(n_legs,)``."""
        if self.t_swing <= 0.0:
            return np.zeros(self.n_legs)
        period, stance, shift = self._ticks
        tick = round(t / _TICK)
        ph = np.mod(tick + shift, period)
        return np.where(ph < stance, 0, period - ph) * _TICK

    def support_margin(self, robot: Robot) -> float:
        """``Σ_i T_stance,i f_max / (m g T)``: above 1 the legs can carry the weight."""
        duty = 1.0 if self.t_swing <= 0 else self.t_stance / self.period
        return self.n_legs * duty * robot.f_max / (robot.mass * 9.81)


def _g(name: str, t_stance: float, t_swing: float, *offsets: float, ref: str = "weight") -> Gait:
    return Gait(name, t_stance, t_swing, tuple(offsets), ref)


# Quadruped legs are (FL, FR, RL, RR). Paper timing: T_swing 0.2 s, T_stance 0.1 s.
_QUAD = (
    _g("stand", 0.3, 0.0, 0.0, 0.0, 0.0, 0.0),
    _g("trot", 0.1, 0.2, 0.0, 0.5, 0.5, 0.0),
    # pace: the paper's u_d = 0. ``so3loco bench gaits --force-reference weight|zero`` (5
    # seeds, 1.5 m/s): "weight" doubles its errors (RMSE R 0.136 vs 0.081 rad, p 0.153 vs
    # 0.064 m). Every other gait of every robot is within ±8 % either way except standing and
    # the wall, where "weight" is the better (quadruped stand p 0.017 vs 0.028 m, wall trot
    # R 0.012 vs 0.015 rad, wall stand R 0.008 vs 0.015 rad): they keep "weight".
    _g("pace", 0.1, 0.2, 0.0, 0.5, 0.0, 0.5, ref="zero"),
    _g("bound", 0.1, 0.2, 0.0, 0.0, 0.5, 0.5),
    # rotary-free transverse gallop: FL, FR 0.1 cycle apart, hinds half a cycle later;
    # the stance union leaves two aerial phases per cycle.
    _g("gallop", 0.1, 0.2, 0.0, 0.9, 0.5, 0.4),
    _g("pronk", 0.1, 0.2, 0.0, 0.0, 0.0, 0.0),
)

GAITS: dict[str, dict[str, Gait]] = {
    # No "stand" for the monopod and the biped: one point foot, or two on a line, cannot hold
    # a rigid body still (the support polygon has no area); they balance by stepping.
    # the hop's stance is short (0.1 s; 0.15 s tracked at 0.86 x its command, the SRB and
    # the articulated monopod alike: `bench gaits --speeds 0.25,0.5,1.0`); a cycle is a whole
    # number of control periods (0.25 s), as every gait's is
    "monopod": {g.name: g for g in (_g("hop", 0.1, 0.15, 0.0),)},
    "biped": {g.name: g for g in (_g("walk", 0.3, 0.2, 0.0, 0.5), _g("run", 0.15, 0.2, 0.0, 0.5))},
    "tripod": {
        g.name: g
        for g in (
            _g("stand", 0.3, 0.0, 0.0, 0.0, 0.0),
            _g("wave", 0.3, 0.1, 0.0, 1 / 3, 2 / 3),
            _g("pronk", 0.15, 0.15, 0.0, 0.0, 0.0),
        )
    },
    "quadruped": {g.name: g for g in _QUAD},
    "quintaped": {
        g.name: g
        for g in (
            _g("stand", 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
            _g("wave", 0.3, 0.1, 0.0, 0.2, 0.4, 0.6, 0.8),
            _g("trot", 0.15, 0.15, 0.0, 0.5, 0.0, 0.5, 0.25),
            _g("pronk", 0.1, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0),
        )
    },
}

# Section V-C: wall climbing with T_swing 0.15 s and T_stance 0.25 s.
WALL_GAITS: dict[str, Gait] = {
    g.name: g for g in (_g("trot", 0.25, 0.15, 0.0, 0.5, 0.5, 0.0), _QUAD[0])
}

DEFAULT_GAIT: dict[str, str] = {
    "monopod": "hop",
    "biped": "walk",
    "tripod": "wave",
    "quadruped": "trot",
    "quintaped": "wave",
}


def gaits_for(robot_name: str, wall: bool = False) -> dict[str, Gait]:
    """The gaits a robot can use (the wall-climbing set when ``wall``)."""
    if wall:
        if robot_name != "quadruped":
            raise ValueError(f"wall climbing is defined for the quadruped, not {robot_name!r}")
        return WALL_GAITS
    try:
        return GAITS[robot_name]
    except KeyError:
        raise ValueError(f"unknown robot {robot_name!r}; valid robots: {sorted(GAITS)}") from None


def get_gait(robot_name: str, gait: str, wall: bool = False) -> Gait:
    """The gait ``gait`` of ``robot_name``; ``ValueError`` naming the valid gaits otherwise."""
    table = gaits_for(robot_name, wall)
    try:
        return table[gait]
    except KeyError:
        raise ValueError(
            f"unknown gait {gait!r} for {robot_name}; valid gaits: {sorted(table)}"
        ) from None
