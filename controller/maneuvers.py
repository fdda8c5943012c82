"""Maneuvers as data: a timed sequence of contact patterns with time-indexed references.

A :class:`Maneuver` is what a gait is for periodic walking — a contact schedule the planner
reads (``contact(times)``, ``time_to_touchdown(t)``) — plus the desired body motion at every
instant, relative to where it starts, about one body axis ``a``:

    R_d(t) = S Exp(θ(t) a),   w_d(t) = S θ̇(t) a,   p_d(t) = p₀ + S Δp(t),   v_d(t) = S Δv(t)

sampled on a 1 ms grid (``times``, ``theta``, ``theta_dot``, ``dp``, ``dv``) and interpolated
linearly. After the last phase the maneuver holds its final state with every foot down.

:func:`backflip` builds the back-flip of a quadruped, a full turn in pitch (nose up first):

| phase  | contact | duration | motion                                                      |
|--------|---------|----------|-------------------------------------------------------------|
| stand  | all     | 0.2 s    | hold the start                                              |
| crouch | all     | 0.25 s   | lower the COM to ``crouch_height`` (smooth step)            |
| push   | all     | T_p      | constant upward acceleration to v₀ and pitch acceleration   |
|        |         |          | to −ω: θ reaches −ω T_p / 2                                 |
| flight | none    | T_f      | ballistic: z = z₀ + v₀ t − g t²/2, θ̇ = −ω                   |
| land   | all     | T_l      | θ̇ from −ω to 0 (θ reaches −2π), vertical velocity to 0     |
| stand  | all     | —        | rise back to the nominal height, hold                       |

with ``v₀ = g T_f / 2`` (landing at the take-off height) and ``ω = 2π / (T_p/2 + T_f + T_l/2)``
so the turn is exactly one revolution. ω_d = θ̇ is part of the reference: an orientation-only
reference lands badly (the flip prototype of the controllers issue).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import so3

__all__ = ["Phase", "Maneuver", "backflip", "MANEUVERS"]

_TICK = 1e-3
_G = 9.81


@dataclass(frozen=True)
class Phase:
    """A contact pattern held for ``duration`` seconds."""

    name: str
    duration: float
    contact: tuple[bool, ...]


@dataclass(frozen=True)
class Maneuver:
    """Phases, an axis and a sampled reference (see the module docstring).

    Attributes:
        name: identifier.
        phases: the timed contact patterns; after them every foot is down.
        axis: the body axis the maneuver turns about, ``(3,)``.
        times: sample times ``(K,)`` from 0 (s).
        theta, theta_dot: angle (rad) and rate (rad/s) about ``axis``, ``(K,)``.
        dp, dv: COM displacement from the start (m) and velocity (m/s), surface frame, ``(K, 3)``.
        height: the COM height the maneuver starts and ends at (m).
        touchdown_height: the COM height at which the feet reach the ground after a flight
            phase (m): :meth:`retime` lands the schedule when the body gets there.
    """

    name: str
    phases: tuple[Phase, ...]
    axis: tuple[float, float, float]
    times: np.ndarray = field(repr=False)
    theta: np.ndarray = field(repr=False)
    theta_dot: np.ndarray = field(repr=False)
    dp: np.ndarray = field(repr=False)
    dv: np.ndarray = field(repr=False)
    height: float = 0.3
    touchdown_height: float = 0.3

    # -- the schedule a planner reads (the same questions a Gait answers) ------------------
    @property
    def n_legs(self) -> int:
        return len(self.phases[0].contact)

    @property
    def duration(self) -> float:
        return sum(p.duration for p in self.phases)

    @property
    def period(self) -> float:
        """The whole maneuver (the observation's phase runs once over it)."""
        return self.duration

    @property
    def t_stance(self) -> float:
        """Stance time used by the foothold rule (13): the landing phase's."""
        stances = [p.duration for p in self.phases if all(p.contact)]
        return min(stances) if stances else 0.1

    @property
    def t_swing(self) -> float:
        """The longest phase with a foot up (> 0: the feet do lift)."""
        return max((p.duration for p in self.phases if not all(p.contact)), default=0.0)

    def _bounds(self) -> np.ndarray:
        return np.round(np.cumsum([p.duration for p in self.phases]) / _TICK).astype(np.int64)

    def phase_index(self, t: float) -> int:
        """Index of the phase at time ``t`` (``len(phases)`` after the end)."""
        return int(np.searchsorted(self._bounds(), round(t / _TICK), side="right"))

    def contact(self, times) -> np.ndarray:
        """Stance flags ``(T, n_legs)`` at ``times``; every foot down after the last phase."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        table = np.array([p.contact for p in self.phases] + [(True,) * self.n_legs], dtype=bool)
        idx = np.searchsorted(self._bounds(), np.round(times / _TICK), side="right")
        return table[idx]

    def time_to_touchdown(self, t: float) -> np.ndarray:
        """Seconds until each leg's next stance begins (0 for a leg in stance), ``(n_legs,)``."""
        now = self.contact([t])[0]
        out = np.zeros(self.n_legs)
        if now.all():
            return out
        starts = np.concatenate([[0.0], np.cumsum([p.duration for p in self.phases])])
        for i in np.nonzero(~now)[0]:
            for k in range(self.phase_index(t) + 1, len(self.phases) + 1):
                down = True if k == len(self.phases) else self.phases[k].contact[i]
                if down:
                    out[i] = starts[k] - t
                    break
        return out

    def retime(
        self, t: float, com_height: float, descending: bool, held: float, max_hold: float
    ) -> float:
        """The schedule's time after a step that reached ``t``, by detected touch-down.

        In a phase with every foot up: touching down (``com_height``, the COM height the
        caller predicts for the end of the coming period, at or below ``touchdown_height``
        while descending) jumps to the next phase's start. Leaving such
        a phase still airborne holds the schedule just before its end, while ``held`` (the
        seconds held so far) is below ``max_hold``. Elsewhere ``t`` is returned.
        """
        bounds = np.cumsum([p.duration for p in self.phases])
        touched = descending and com_height <= self.touchdown_height
        k = self.phase_index(t)
        if k < len(self.phases) and not any(self.phases[k].contact):
            return float(bounds[k]) if touched else t
        prev = k - 1
        if 0 <= prev < len(self.phases) and not any(self.phases[prev].contact):
            if not touched and held < max_hold - 1e-9 and t - bounds[prev] < 0.05:
                return float(bounds[prev] - _TICK)
        return t

    # -- the reference ---------------------------------------------------------------------
    def reference(self, frame: np.ndarray, origin: np.ndarray, times) -> tuple:
        """``(R_d (T, 3, 3), w_d (T, 3), p_d (T, 3), v_d (T, 3))`` (world) at ``times``."""
        t = np.clip(np.atleast_1d(np.asarray(times, dtype=float)), 0.0, self.times[-1])
        theta = np.interp(t, self.times, self.theta)
        rate = np.interp(t, self.times, self.theta_dot)
        dp = np.stack([np.interp(t, self.times, self.dp[:, j]) for j in range(3)], axis=-1)
        dv = np.stack([np.interp(t, self.times, self.dv[:, j]) for j in range(3)], axis=-1)
        axis = np.asarray(self.axis, dtype=float)
        R_d = frame @ so3.exp(theta[:, None] * axis)
        w_d = (rate[:, None] * axis) @ frame.T
        return R_d, w_d, origin + dp @ frame.T, dv @ frame.T

    def turned(self) -> float:
        """The angle turned over the whole maneuver (rad)."""
        return float(self.theta[-1] - self.theta[0])


def _smoothstep(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s = np.clip(s, 0.0, 1.0)
    return 3 * s**2 - 2 * s**3, 6 * s - 6 * s**2


def backflip(
    n_legs: int = 4,
    height: float = 0.3,
    crouch_height: float = 0.12,
    t_push: float = 0.1,
    t_flight: float = 0.45,
    t_land: float = 0.1,
    t_crouch: float = 0.25,
    t_rise: float = 0.4,
) -> Maneuver:
    """The back-flip (module docstring): take-off and landing at ``crouch + push`` height."""
    for name, value in (
        ("height", height),
        ("crouch_height", crouch_height),
        ("t_push", t_push),
        ("t_flight", t_flight),
        ("t_land", t_land),
        ("t_crouch", t_crouch),
        ("t_rise", t_rise),
    ):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"backflip {name} must be a positive finite number, got {value!r}")
    if crouch_height >= height:
        raise ValueError(f"crouch_height {crouch_height} must be below height {height}")
    v0 = _G * t_flight / 2.0  # take-off vertical speed
    accel = v0 / t_push
    z_to = crouch_height + 0.5 * accel * t_push**2  # take-off (and landing) height
    omega = 2 * math.pi / (t_push / 2 + t_flight + t_land / 2)
    down, up = (True,) * n_legs, (False,) * n_legs
    phases = (
        Phase("stand", 0.2, down),
        Phase("crouch", t_crouch, down),
        Phase("push", t_push, down),
        Phase("flight", t_flight, up),
        Phase("land", t_land, down),
    )
    starts = np.concatenate([[0.0], np.cumsum([p.duration for p in phases])])
    total = starts[-1] + t_rise + 0.1
    t = np.arange(0.0, total + _TICK / 2, _TICK)
    z = np.full_like(t, height)
    vz = np.zeros_like(t)
    th = np.zeros_like(t)
    thd = np.zeros_like(t)
    # crouch
    m = (t >= starts[1]) & (t < starts[2])
    s, ds = _smoothstep((t[m] - starts[1]) / t_crouch)
    z[m] = height - (height - crouch_height) * s
    vz[m] = -(height - crouch_height) * ds / t_crouch
    # push
    m = (t >= starts[2]) & (t < starts[3])
    tau = t[m] - starts[2]
    z[m] = crouch_height + 0.5 * accel * tau**2
    vz[m] = accel * tau
    th[m] = -0.5 * (omega / t_push) * tau**2
    thd[m] = -(omega / t_push) * tau
    th_to = -0.5 * omega * t_push
    # flight
    m = (t >= starts[3]) & (t < starts[4])
    tau = t[m] - starts[3]
    z[m] = z_to + v0 * tau - 0.5 * _G * tau**2
    vz[m] = v0 - _G * tau
    th[m] = th_to - omega * tau
    thd[m] = -omega
    th_td = th_to - omega * t_flight
    # land: rotation and descent brought to rest over t_land
    m = (t >= starts[4]) & (t < starts[5])
    tau = t[m] - starts[4]
    th[m] = th_td - omega * (tau - 0.5 * tau**2 / t_land)
    thd[m] = -omega * (1.0 - tau / t_land)
    z[m] = z_to - v0 * (tau - 0.5 * tau**2 / t_land)
    vz[m] = -v0 * (1.0 - tau / t_land)
    z_land = z_to - 0.5 * v0 * t_land
    # rise to the nominal height, then hold
    m = t >= starts[5]
    s, ds = _smoothstep((t[m] - starts[5]) / t_rise)
    z[m] = z_land + (height - z_land) * s
    vz[m] = (height - z_land) * ds / t_rise
    th[m] = -2 * math.pi
    dp = np.zeros((t.size, 3))
    dv = np.zeros((t.size, 3))
    dp[:, 2] = z - height
    dv[:, 2] = vz
    return Maneuver("backflip", phases, (0.0, 1.0, 0.0), t, th, thd, dp, dv, height, z_to)


MANEUVERS = {"backflip": backflip}
"""Maneuver builders by name (each returns a :class:`Maneuver` for its defaults)."""
