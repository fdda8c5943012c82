"""Maneuvers as data: a timed sequence of contact patterns with time-indexed references.

A :class:`Maneuver` is what a gait is for periodic walking — a contact schedule the planner
reads (``contact(times)``, ``time_to_touchdown(t)``) — plus the desired body motion at every
instant, relative to where it starts:

    R_d(t) = S Q(t),   w_d(t) = S ω(t),   p_d(t) = p₀ + S Δp(t),   v_d(t) = S Δv(t)

with ``Q(t) ∈ SO(3)`` the rotation from the start and ``ω`` its rate in the start's frame
(``Q̇ Qᵀ = [ω]×``), sampled on a 1 ms grid (``times``, ``rotation``, ``rate``, ``dp``, ``dv``).
Between samples the rotation is interpolated on the manifold, ``Q_k Exp(s Log(Q_kᵀ Q_k+1))``,
the rest linearly. After the last phase the maneuver holds its final state with every foot
down.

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

:func:`flips` chains full turns about body axes, each from a stand, through the table
above, back to the stand; :func:`side_back_flip` is a side flip (about the long axis x̂) then
a back-flip (about −ŷ). It is the maneuver no Euler chart serves: a chart keeps one angle
large and exact (the convex MPC's linearisation) and the others small, and its middle angle
is singular at ±90°; the side flip turns x through a full circle and the back-flip y, so
the roll-first chart meets its singularity (pitch ±90°) in the back-flip, the pitch-first
chart its own (roll ±90°) in the side flip, and the ZYX chart, which keeps roll small,
fails in the side flip (and would meet pitch ±90° in the back-flip). (A flip with a half
twist was tried first. For a body symmetric about its long axis, as Table I's is
(I_y = I_z), a torque-free flight from the standing orientation is ``Exp(Φ â) Exp(κ Φ x̂)``
with κ proportional to a_x, the tilt of its momentum â towards x̂; that equals R_z(π) only
for â = ±ẑ: no half twist lands turned about the vertical after a somersault. One full
twist is torque-free, about an axis tilted asin(I_x / (I_⊥ − I_x)) = 14° towards x̂, but
its take-off needs roll, pitch and yaw momentum at once from a 0.26 m wide stance; in trials
made by hand (docs/paper.md, departures) it was 8 % inside what the friction cones and f_max
give, and the NMPC took off with 78–89 % of it.)

:func:`floor_to_wall` walks a quadruped up to a wall that meets the floor, pitches it nose-up
through 90° onto the wall and climbs (the terrain :class:`~so3loco.controller.terrain.
FloorWall`); its feet keep a gait's contact pattern throughout. In the (x, z) plane of the
start, with the wall at x = D, the nose-up angle α = −θ, the hip offset a (COM to the front
and hind hips along the body) and the hip-to-face reach L = the height h:

| phase | motion                                                                       |
|-------|------------------------------------------------------------------------------|
| stand | hold the start, every foot down                                              |
| walk  | to the turn's start C(0), rest to rest (a smooth step)                       |
| turn  | α from 0 to π/2 (a smooth step over ``t_turn``), the COM on C(α) below       |
| climb | up the wall by ``climb``, rest to rest; then hold, every foot down           |

    C(α) = (F_x − a cos α,  H_z + a sin α),   F_x = D − max~(g, L_f sin α),
    H_z = max~(g, L_h cos α),   L_f = L − c (1 − cos α),   L_h = L − c (1 − sin α)

F_x is the front hips' x, H_z the hind hips' height, max~ a smooth maximum: while the front
hips reach the wall along the body's down axis they stay L_f from it along that axis, and
the hind hips L_h from the floor. Each pair crouches by up to c (``crouch``) while the other
pair is still on its first face, so the front legs reach the floor as the body rears and the
hind legs the wall as it rises; the gap g keeps the nose off the wall as it rears and the
tail off the floor as it rises. A foot lands where the ray from its hip along the body's
down axis meets the ground first (``surface_turns``: the steps are planned in the body's
plane), so the front feet move onto the wall early in the turn and the hind feet late.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import so3
from .gaits import WALL_GAITS

__all__ = [
    "Phase",
    "Maneuver",
    "flips",
    "backflip",
    "tall_backflip",
    "side_back_flip",
    "floor_to_wall",
    "MANEUVERS",
    "WALL_DISTANCE",
]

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
    """Phases and a sampled reference (see the module docstring).

    Attributes:
        name: identifier.
        phases: the timed contact patterns; after them every foot is down.
        times: sample times ``(K,)`` from 0 (s).
        rotation: the rotation from the start Q ``(K, 3, 3)``.
        rate: its rate ω (rad/s) in the start's frame, ``Q̇ Qᵀ = [ω]×``, ``(K, 3)``.
        dp, dv: COM displacement from the start (m) and velocity (m/s), surface frame, ``(K, 3)``.
        height: the COM height the maneuver starts and ends at (m).
        touchdown_height: the COM height at which the feet reach the ground after a flight
            phase (m): :meth:`retime` lands the schedule when the body gets there.
        surface_turns: the feet step in the plane of the turned body (``R_d e_z`` is the
            normal the steps are planned in), as from a floor onto a wall; False: in the
            start surface's plane (a flip turns the body, not the ground).
        episode_time: how long an episode of it lasts (s), the hold after the phases
            included.
        stance_time: each foot's stance (s) in a maneuver that walks (the gait's); None
            takes the shortest phase with every foot down.
        min_legs: the fewest feet it can be done on (a flip lands on four).
    """

    name: str
    phases: tuple[Phase, ...]
    times: np.ndarray = field(repr=False)
    rotation: np.ndarray = field(repr=False)
    rate: np.ndarray = field(repr=False)
    dp: np.ndarray = field(repr=False)
    dv: np.ndarray = field(repr=False)
    height: float = 0.3
    touchdown_height: float = 0.3
    surface_turns: bool = False
    episode_time: float = 2.5
    stance_time: float | None = None
    min_legs: int = 4
    steps: np.ndarray = field(init=False, repr=False, compare=False)
    """``Log(Q_kᵀ Q_k+1)`` between consecutive samples ``(K−1, 3)``: the geodesic
    :meth:`reference` interpolates along, computed once."""
    bounds: np.ndarray = field(init=False, repr=False, compare=False)
    """Each phase's end, in ticks of the sampling ``(len(phases),)``, computed once."""

    def __post_init__(self) -> None:
        Q = np.asarray(self.rotation, dtype=float)
        object.__setattr__(self, "steps", so3.log(np.einsum("kji,kjl->kil", Q[:-1], Q[1:])))
        ends = np.cumsum([p.duration for p in self.phases]) / _TICK
        object.__setattr__(self, "bounds", np.round(ends).astype(np.int64))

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
        """Stance time used by the foothold rule (13): ``stance_time`` where given (the
        gait's, for a maneuver that walks), else the landing phase's."""
        if self.stance_time is not None:
            return self.stance_time
        stances = [p.duration for p in self.phases if all(p.contact)]
        return min(stances) if stances else 0.1

    @property
    def t_swing(self) -> float:
        """The longest phase with a foot up (> 0: the feet do lift)."""
        return max((p.duration for p in self.phases if not all(p.contact)), default=0.0)

    def phase_index(self, t: float) -> int:
        """Index of the phase at time ``t`` (``len(phases)`` after the end)."""
        return int(np.searchsorted(self.bounds, round(t / _TICK), side="right"))

    def airborne(self, t: float) -> bool:
        """True in a phase with every foot up (a flight) at time ``t``."""
        k = self.phase_index(t)
        return k < len(self.phases) and not any(self.phases[k].contact)

    def before_flight(self, t: float) -> bool:
        """True in the phase just before a flight (the push off), at time ``t``."""
        k = self.phase_index(t)
        phases = self.phases
        return k + 1 < len(phases) and any(phases[k].contact) and not any(phases[k + 1].contact)

    @property
    def flies(self) -> bool:
        """Whether any phase has every foot up."""
        return any(not any(p.contact) for p in self.phases)

    def contact(self, times) -> np.ndarray:
        """Stance flags ``(T, n_legs)`` at ``times``; every foot down after the last phase."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        table = np.array([p.contact for p in self.phases] + [(True,) * self.n_legs], dtype=bool)
        idx = np.searchsorted(self.bounds, np.round(times / _TICK), side="right")
        return table[idx]

    def contact_at(self, t: float) -> np.ndarray:
        """Stance flags at one time ``t``, ``(n_legs,)`` bool: ``contact([t])[0]``."""
        return self.contact([t])[0]

    def time_to_touchdown(self, t: float) -> np.ndarray:
        """Seconds until each leg's next stance begins (0 for a leg in stance), ``(n_legs,)``."""
        now = self.contact_at(t)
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
        if self.airborne(t):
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
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
        s = ((t - self.times[k]) / (self.times[k + 1] - self.times[k]))[:, None]
        Q = self.rotation[k] @ so3.exp(s * self.steps[k])

        def lerp(a):
            return a[k] + s * (a[k + 1] - a[k])

        w_d, p_d, v_d = lerp(self.rate) @ frame.T, origin + lerp(self.dp) @ frame.T, lerp(self.dv)
        return frame @ Q, w_d, p_d, v_d @ frame.T

    def step_reference(self, frame: np.ndarray, now: float, touchdowns) -> tuple | None:
        """For steps that touch down at the schedule times ``touchdowns (L,)``, the reference
        at their mid-stance: ``(Δp_d (L, 3), R_d (L, 3, 3), v_d (L, 3))`` (world), Δp_d from
        the time ``now``; None unless ``surface_turns`` (the planner's
        :class:`~so3loco.controller.planner.reference.StepReference`)."""
        if not self.surface_turns:
            return None
        mid = np.asarray(touchdowns, dtype=float) + 0.5 * self.t_stance
        R_d, _, p_d, v_d = self.reference(frame, np.zeros(3), mid)
        p_now = self.reference(frame, np.zeros(3), [now])[2][0]
        return p_d - p_now, R_d, v_d

    def arc(self) -> float:
        """The angle turned along the way, ``∫ ‖ω‖ dt`` (rad; trapezoid rule on the samples):
        2π for a back-flip, whose rotation ends where it began."""
        speed = np.linalg.norm(self.rate, axis=-1)
        return float(np.sum(0.5 * (speed[1:] + speed[:-1]) * np.diff(self.times)))


def _check_positive(builder: str, **values) -> None:
    """``ValueError`` naming the first value that is not a positive finite number."""
    for name, value in values.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{builder} {name} must be a positive finite number, got {value!r}")


def _smoothstep(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s = np.clip(s, 0.0, 1.0)
    return 3 * s**2 - 2 * s**3, 6 * s - 6 * s**2


def _fill_flip(
    t,
    t0,
    n_legs,
    height,
    crouch_height,
    t_push,
    t_flight,
    t_land,
    t_crouch,
    t_rise,
    z,
    vz,
    phi,
    phi_dot,
):
    """One flip from ``t0`` (module docstring's table) into ``z, vz`` (COM height and rate) and
    ``phi, phi_dot`` (its turn, 0 → 2π) on the grid ``t``, from its crouch on: the stand
    before is left as it is. Returns its phases, the time its rise ends and the take-off
    height."""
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
    starts = t0 + np.concatenate([[0.0], np.cumsum([p.duration for p in phases])])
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
    phi[m] = 0.5 * (omega / t_push) * tau**2
    phi_dot[m] = (omega / t_push) * tau
    phi_to = 0.5 * omega * t_push
    # flight
    m = (t >= starts[3]) & (t < starts[4])
    tau = t[m] - starts[3]
    z[m] = z_to + v0 * tau - 0.5 * _G * tau**2
    vz[m] = v0 - _G * tau
    phi[m] = phi_to + omega * tau
    phi_dot[m] = omega
    phi_td = phi_to + omega * t_flight
    # land: rotation and descent brought to rest over t_land
    m = (t >= starts[4]) & (t < starts[5])
    tau = t[m] - starts[4]
    phi[m] = phi_td + omega * (tau - 0.5 * tau**2 / t_land)
    phi_dot[m] = omega * (1.0 - tau / t_land)
    z[m] = z_to - v0 * (tau - 0.5 * tau**2 / t_land)
    vz[m] = -v0 * (1.0 - tau / t_land)
    z_land = z_to - 0.5 * v0 * t_land
    # rise to the nominal height, then hold
    m = t >= starts[5]
    s, ds = _smoothstep((t[m] - starts[5]) / t_rise)
    z[m] = z_land + (height - z_land) * s
    vz[m] = (height - z_land) * ds / t_rise
    phi[m] = 2 * math.pi
    return phases, float(starts[5] + t_rise), z_to


def flips(
    axes,
    name: str,
    n_legs: int = 4,
    height: float = 0.3,
    crouch_height: float = 0.12,
    t_push: float = 0.1,
    t_flight: float = 0.45,
    t_land: float = 0.1,
    t_crouch: float = 0.25,
    t_rise: float = 0.4,
) -> Maneuver:
    """Full turns one after the other, the j-th about the body axis ``axes[j] (3,)`` (module
    docstring): ``Q(t) = Π_j Exp(φ_j(t) a_j)`` with each φ_j the back-flip's profile, 0
    before its flip and 2π after (so one factor at a time is not the identity), and
    ``ω = φ̇_j a_j`` in the flip under way. Every flip takes off and lands at ``crouch +
    push`` height and rises back to ``height`` before the next."""
    _check_positive(
        name,
        height=height,
        crouch_height=crouch_height,
        t_push=t_push,
        t_flight=t_flight,
        t_land=t_land,
        t_crouch=t_crouch,
        t_rise=t_rise,
    )
    if crouch_height >= height:
        raise ValueError(f"crouch_height {crouch_height} must be below height {height}")
    units = np.asarray(axes, dtype=float).reshape(-1, 3)
    if not len(units) or not np.allclose(np.linalg.norm(units, axis=1), 1.0):
        raise ValueError(f"{name} axes must be unit vectors (3,), got {np.asarray(axes).tolist()}")
    one = 0.2 + t_crouch + t_push + t_flight + t_land + t_rise  # a flip, stand to risen
    total = len(units) * one + 0.1
    t = np.arange(0.0, total + _TICK / 2, _TICK)
    z = np.full_like(t, height)
    vz = np.zeros_like(t)
    rotation = np.broadcast_to(np.eye(3), (t.size, 3, 3)).copy()
    rate = np.zeros((t.size, 3))
    phases: list[Phase] = []
    t0 = 0.0
    for j, axis in enumerate(units):
        phi, phi_dot = np.zeros_like(t), np.zeros_like(t)
        own, t0, z_to = _fill_flip(
            t,
            t0,
            n_legs,
            height,
            crouch_height,
            t_push,
            t_flight,
            t_land,
            t_crouch,
            t_rise,
            z,
            vz,
            phi,
            phi_dot,
        )
        phases += own
        if j + 1 < len(units):
            phases.append(Phase("rise", t_rise, (True,) * n_legs))
        rotation = rotation @ so3.exp(phi[:, None] * axis)
        rate += phi_dot[:, None] * axis
    dp = np.zeros((t.size, 3))
    dv = np.zeros((t.size, 3))
    dp[:, 2] = z - height
    dv[:, 2] = vz
    # the episode holds the stand 0.9 s after the last rise (the back-flip's 2.5 s)
    return Maneuver(
        name,
        tuple(phases),
        t,
        rotation,
        rate,
        dp,
        dv,
        height,
        z_to,
        episode_time=round(total + 0.9, 6),
    )


def backflip(n_legs: int = 4, **timing) -> Maneuver:
    """The back-flip (module docstring), a full turn about −ŷ (nose up first): take-off and
    landing at ``crouch + push`` height. ``timing``: :func:`flips`' heights and durations."""
    return flips(((0.0, -1.0, 0.0),), "backflip", n_legs, **timing)


def tall_backflip(n_legs: int = 4, **timing) -> Maneuver:
    """The back-flip from a crouch at 0.2 m instead of 0.12 m, for legs with knees (the
    articulated back-flip, ``so3loco/QuadrupedBackflip-v0``): the body pitches 0.57 rad
    nose-up in the push, which lowers the rear hips by 0.3 m · sin 0.57 = 0.16 m; from the
    lower crouch they come within 7 cm of the floor and the rear legs fold past their knees'
    range. ``timing``: :func:`flips`' heights and durations."""
    return flips(((0.0, -1.0, 0.0),), "tall_backflip", n_legs, **{"crouch_height": 0.2, **timing})


def side_back_flip(n_legs: int = 4, **timing) -> Maneuver:
    """A side flip (a full turn about the body's long axis x̂, rolling to the right) then a
    back-flip (about −ŷ), each from a stand and back to it (module docstring)."""
    return flips(((1.0, 0.0, 0.0), (0.0, -1.0, 0.0)), "side_back_flip", n_legs, **timing)


WALL_DISTANCE = 1.0
"""How far ahead of the start the floor-to-wall terrain's wall stands (m): the maneuver
:func:`floor_to_wall` and the terrain ``"floor_to_wall"`` (``envs/task/terrains.py``) read it."""


def _smooth_max(a, b, eps: float = 0.02):
    return 0.5 * (a + b + np.sqrt((a - b) ** 2 + eps**2))


def floor_to_wall(
    n_legs: int = 4,
    gait=None,
    height: float = 0.3,
    wall_distance: float = WALL_DISTANCE,
    hip_offset: float = 0.3,
    gap: float = 0.04,
    crouch: float = 0.08,
    speed: float = 0.3,
    t_turn: float = 3.0,
    climb: float = 0.5,
    t_stand: float = 0.4,
    t_hold: float = 0.5,
) -> Maneuver:
    """The floor-to-wall transition (module docstring) of a robot whose front and hind hips
    sit ``hip_offset`` ahead of and behind the COM.

    ``gait``: the contact pattern of the walk, turn and climb (a :class:`~so3loco.controller.
    gaits.Gait`; section V-C's wall trot when None); ``speed`` the peak speed of the walk and
    the climb (m/s).
    """
    gait = WALL_GAITS["trot"] if gait is None else gait
    if gait.n_legs != n_legs:
        raise ValueError(f"floor_to_wall gait {gait.name!r} has {gait.n_legs} legs, not {n_legs}")
    _check_positive(
        "floor_to_wall",
        height=height,
        wall_distance=wall_distance,
        hip_offset=hip_offset,
        gap=gap,
        crouch=crouch,
        speed=speed,
        t_turn=t_turn,
        climb=climb,
        t_stand=t_stand,
        t_hold=t_hold,
    )
    D, a, L, g = wall_distance, hip_offset, height, gap

    def turn_com(alpha):
        # the legs on the far face crouch by `crouch` while the others still reach the
        # near one: the hind legs as the front feet leave the floor, the front as the hind do
        reach_front = L - crouch * (1.0 - np.cos(alpha))
        reach_hind = L - crouch * (1.0 - np.sin(alpha))
        f_x = D - _smooth_max(g, reach_front * np.sin(alpha))
        h_z = _smooth_max(g, reach_hind * np.cos(alpha))
        return np.stack([f_x - a * np.cos(alpha), h_z + a * np.sin(alpha)], axis=-1)

    start, end = turn_com(0.0), turn_com(0.5 * math.pi)
    if start[0] <= 0.0:
        raise ValueError(
            f"floor_to_wall wall_distance {D} leaves no walk: the turn starts at "
            f"x = {start[0]:.2f} m"
        )
    # a smooth step peaks at 1.5 × its mean speed; durations on the sampling grid
    t_walk = _TICK * round(1.5 * float(start[0]) / speed / _TICK)
    t_climb = _TICK * round(1.5 * climb / speed / _TICK)
    t_move = t_walk + t_turn + t_climb
    starts = np.cumsum([0.0, t_stand, t_walk, t_turn, t_climb])
    total = starts[-1] + t_hold
    t = np.arange(0.0, total + _TICK / 2, _TICK)
    xz = np.zeros((t.size, 2))
    xz[:, 1] = L
    alpha = np.zeros_like(t)
    m = (t >= starts[1]) & (t < starts[2])
    s, _ = _smoothstep((t[m] - starts[1]) / t_walk)
    xz[m] = np.array([0.0, L]) + s[:, None] * (start - np.array([0.0, L]))
    m = (t >= starts[2]) & (t < starts[3])
    s, _ = _smoothstep((t[m] - starts[2]) / t_turn)
    alpha[m] = 0.5 * math.pi * s
    xz[m] = turn_com(alpha[m])
    m = t >= starts[3]
    s, _ = _smoothstep((t[m] - starts[3]) / t_climb)
    alpha[m] = 0.5 * math.pi
    xz[m] = end + s[:, None] * np.array([0.0, climb])
    dp = np.zeros((t.size, 3))
    dp[:, 0], dp[:, 2] = xz[:, 0], xz[:, 1] - L
    dv = np.gradient(dp, t, axis=0)
    theta = -alpha
    theta_dot = np.gradient(theta, t)
    # the gait's pattern, run-length coded on the tick grid, after the stand
    ticks = np.arange(int(round(t_move / _TICK))) * _TICK
    pattern = gait.contact(ticks)
    change = np.nonzero(np.any(pattern[1:] != pattern[:-1], axis=1))[0] + 1
    bounds = np.concatenate([[0], change, [len(ticks)]])
    phases = [Phase("stand", t_stand, (True,) * n_legs)]
    for b0, b1 in zip(bounds[:-1], bounds[1:], strict=True):
        phases.append(
            Phase(gait.name, float((b1 - b0) * _TICK), tuple(bool(c) for c in pattern[b0]))
        )
    y = np.array([0.0, 1.0, 0.0])
    return Maneuver(
        "floor_to_wall",
        tuple(phases),
        t,
        so3.exp(theta[:, None] * y),
        theta_dot[:, None] * y,
        dp,
        dv,
        L,
        L,
        surface_turns=True,
        episode_time=float(total),
        stance_time=gait.t_stance,
    )


MANEUVERS = {
    "backflip": backflip,
    "tall_backflip": tall_backflip,
    "side_back_flip": side_back_flip,
    "floor_to_wall": floor_to_wall,
}
"""Maneuver builders by name (each returns a :class:`Maneuver` for its defaults)."""
