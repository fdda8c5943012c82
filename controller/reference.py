"""From a command to one NMPC problem: reference trajectory, contact schedule, footholds (13).

A command is a heading-frame velocity ``(v_x, v_y)``, a yaw rate about the surface normal and
a height above the surface. The reference is written in the surface frame ``S = [t₁ t₂ n]``:

    ψ(t)   = ψ₀ + ψ̇ t,             R_d(t) = S R_z(ψ(t))                (desired_rotation)
    v_d(t) = R_d(t) (v_x, v_y, 0),  w_d = S (0, 0, ψ̇)   (world)        (desired_velocity)
    p_d(t) = p_d,0 + ∫₀ᵗ v_d(s) ds = p_d,0 + S R_z(ψ₀) Σ(ψ̇ t) (v_x, v_y, 0)   (path_displacement)

with ``Σ(a) = [[sin a, cos a − 1], [1 − cos a, sin a]] / ψ̇`` the exact arc of a constant
turn (``t I`` when ψ̇ = 0). (A forward-Euler sum ``Σ_j v_d,j Δt`` instead cuts every corner
outward: the reference then runs a wider circle than the command.)

``p_d,0`` is the reference anchor: the env integrates the command into it each period, with
its tangential offset from the robot capped (``ReferenceAnchor.follow``) so a large push
does not leave a far-away target.

Footholds (13), with a centripetal term:

    p_f = p_h + ½ v_d T_st + sqrt(h / g) (v − v_d) + (h / g) ψ̇ v × n,   on the surface,

with ``p_h`` the hip at touch-down: on the body moved along the reference path
(``hip_velocity="commanded"``) or at the measured velocity (``"measured"``), and turned to
the desired heading then. :func:`touchdown_footholds` is the one place this is computed: the
planner's lever arms and the env's swing targets and touch-downs all call it.

The last term puts the foot where a turn needs it: in a steady turn the COM accelerates by
``a_c = ψ̇ n × v`` toward the centre, and a ground force through the COM supplies it with no
moment only if the foot sits ``h a_c / g`` outward. MIT's heuristic (Di Carlo et al. 2018)
has the same direction with the coefficient ½ sqrt(h/g), 2.9 times larger at h = 0.3 m;
measured during development on the SRB quadruped at 1.0 m/s and 1.5 rad/s (3 seeds; the
turn task of ``so3loco bench controllers`` remeasures the last): no term runs a circle of
radius 0.77 m instead of 0.667 m, 15 % fast with a 0.25 m/s outward slip; MIT's coefficient
runs 0.58 m, 13 % slow, slipping inward; (h/g) runs 0.68 m at 1.02 m/s with no slip.

Over a terrain (:mod:`~so3loco.controller.terrain`) the planner asks the ground, never its
kind: the ground lands each foothold (``Terrain.land``: settled off edges and draped onto a
relief; on a floor meeting a wall, where the ray from the hip first meets a face), each
stance point's force limits are written in the contact frame there, and p_d, v_d ride the
elevation under the hips (:func:`reference_trajectory`). The flat terrain answers as the
plane, bit for bit. A maneuver that turns from one face to another plans its steps from its
own reference at mid-stance (:class:`StepReference`).

In :func:`plan` a leg already in stance keeps its foot. The lever arms ``r_ik = p_f − p̂_k``
use the planned COM ``p̂_k = p₀ + (p_d,k − p_d,0)`` (reference displacement from the
measured position) and are fixed for the solve.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import so3
from .dynamics import BodyState
from .gaits import Gait
from .robots import Robot
from .surface import ForceLimits, Surface
from .terrain import FlatTerrain, Terrain

__all__ = [
    "Command",
    "ReferenceAnchor",
    "Reference",
    "StepReference",
    "MPCProblem",
    "HIP_VELOCITIES",
    "plan",
    "foothold",
    "touchdown_footholds",
    "desired_rotation",
    "desired_velocity",
    "tracking",
    "path_displacement",
]

HIP_VELOCITIES = ("commanded", "measured")


@dataclass(frozen=True)
class Command:
    """Command: heading-frame ``vx``, ``vy`` (m/s), ``yaw_rate`` (rad/s), ``height`` (m)."""

    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0
    height: float = 0.3

    def __post_init__(self) -> None:
        for name in ("vx", "vy", "yaw_rate", "height"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"command {name} must be finite, got {value!r}")


def _rot_z(psi: np.ndarray) -> np.ndarray:
    c, s = np.cos(psi), np.sin(psi)
    out = np.zeros(np.shape(psi) + (3, 3))
    out[..., 0, 0] = c
    out[..., 0, 1] = -s
    out[..., 1, 0] = s
    out[..., 1, 1] = c
    out[..., 2, 2] = 1.0
    return out


def desired_rotation(surface: Surface, yaw) -> np.ndarray:
    """``R_d = S R_z(ψ)`` for a heading ``yaw``, scalar or ``(K,)``: ``(3, 3)`` or ``(K, 3, 3)``."""
    return surface.frame @ _rot_z(np.asarray(yaw, dtype=float))


def desired_velocity(R_d: np.ndarray, command: Command) -> np.ndarray:
    """``v_d = R_d (v_x, v_y, 0)`` (world), ``(..., 3)``."""
    return R_d @ np.array([command.vx, command.vy, 0.0])


def tracking(
    surface: Surface, yaw: float, command: Command, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What a rotation ``R (3, 3)`` is tracked against: ``(R_d, v_d, Log(R_dᵀ R))``, each
    ``(3, 3)``, ``(3,)``, ``(3,)``, for the heading ``yaw`` and the ``command``."""
    R_d = desired_rotation(surface, yaw)
    return R_d, desired_velocity(R_d, command), so3.log(R_d.T @ R)


def path_displacement(surface: Surface, yaw: float, command: Command, t) -> np.ndarray:
    """``∫₀ᵗ v_d(s) ds`` from heading ``yaw`` for times ``t`` (scalar or ``(K,)``), world.

    The exact arc of the constant turn ψ̇ (module docstring): ``(3,)`` or ``(K, 3)``.
    """
    t = np.asarray(t, dtype=float)
    a = command.yaw_rate * t
    small = np.abs(a) < 1e-6
    safe = np.where(small, 1.0, command.yaw_rate)
    # ∫₀ᵗ R_z(ψ̇ s) ds = [[c1, -c2], [c2, c1]] with c1 = sin(a)/ψ̇, c2 = (1 − cos a)/ψ̇
    c1 = np.where(small, t, np.sin(a) / safe)
    c2 = np.where(small, 0.5 * a * t, 2.0 * np.sin(0.5 * a) ** 2 / safe)
    vx, vy = command.vx, command.vy
    local = np.stack([c1 * vx - c2 * vy, c2 * vx + c1 * vy, np.zeros_like(t)], axis=-1)
    return local @ desired_rotation(surface, yaw).T


@dataclass
class ReferenceAnchor:
    """The reference's current point: COM position ``p`` (world) and heading ``yaw``."""

    p: np.ndarray
    yaw: float

    def advance(self, surface: Surface, command: Command, dt: float) -> None:
        """Move along the commanded path (the exact arc) for one period."""
        self.p = self.p + path_displacement(surface, self.yaw, command, dt)
        self.yaw = self.yaw + dt * command.yaw_rate
        n = surface.normal
        self.p = self.p + (command.height - surface.height(self.p)) * n

    def follow(self, surface: Surface, p_body: np.ndarray, max_offset: float) -> None:
        """Cap the tangential distance between the anchor and the body at ``max_offset``."""
        d = self.p - p_body
        d_t = d - (d @ surface.normal) * surface.normal
        dist = float(np.linalg.norm(d_t))
        if dist > max_offset:
            self.p = self.p - d_t * (1.0 - max_offset / dist)


def advance_anchor(anchor: ReferenceAnchor, surface: Surface, command: Command, dt: float):
    """``anchor.advance(surface, command, dt)``: the planners' common call."""
    anchor.advance(surface, command, dt)


def follow_anchor(anchor: ReferenceAnchor, surface: Surface, p_body, max_offset: float):
    """``anchor.follow(surface, p_body, max_offset)``: the planners' common call."""
    anchor.follow(surface, p_body, max_offset)


@dataclass(frozen=True)
class Reference:
    """Desired states at steps 0..N: R ``(N+1, 3, 3)``, w, p, v ``(N+1, 3)`` (world)."""

    R: np.ndarray
    w: np.ndarray
    p: np.ndarray
    v: np.ndarray


@dataclass(frozen=True)
class StepReference:
    """What a maneuver's reference says about each step, at the middle of its stance.

    Attributes:
        displacement: the reference COM's move from now to mid-stance ``(L, 3)`` (world).
        R: the desired orientation at mid-stance ``(L, 3, 3)``; its third column is the
            normal of the plane the step is planned in (the body's, as it turns from one face
            to another).
        v: the desired COM velocity at mid-stance ``(L, 3)`` (world).
    """

    displacement: np.ndarray
    R: np.ndarray
    v: np.ndarray


def reference_trajectory(
    surface: Surface,
    anchor: ReferenceAnchor,
    command: Command,
    horizon: int,
    dt: float,
    terrain: Terrain | None = None,
    hips: np.ndarray | None = None,
) -> Reference:
    """The reference over ``horizon`` steps from the anchor (module docstring).

    Over a ``terrain`` the COM reference is raised along the normal by the mean elevation
    ``ē(t)`` under the hips ``hips (n_legs, 3)`` (body frame), so the height command stays a
    height above the ground the feet stand on; the desired velocity gains its rate ``dē/dt``
    (central differences over the horizon), so p_d and v_d agree on a slope.
    """
    t = dt * np.arange(horizon + 1)
    R_d = desired_rotation(surface, anchor.yaw + command.yaw_rate * t)
    v_d = desired_velocity(R_d, command)
    p_d = anchor.p + path_displacement(surface, anchor.yaw, command, t)
    if terrain is not None and terrain.relief and hips is not None:
        under = terrain.elevation(p_d[:, None, :] + np.einsum("kij,lj->kli", R_d, hips))
        rise = under.mean(axis=1)
        p_d = p_d + rise[:, None] * surface.normal
        if horizon > 0:
            v_d = v_d + np.gradient(rise, dt)[:, None] * surface.normal
    w_d = np.tile(surface.frame @ np.array([0.0, 0.0, command.yaw_rate]), (horizon + 1, 1))
    return Reference(R_d, w_d, p_d, v_d)


@dataclass(frozen=True)
class MPCProblem:
    """Everything one NMPC solve needs besides the state.

    Attributes:
        contact: stance flags ``(N, n_legs)`` for steps 0..N−1.
        lever: lever arms r_ik ``(N, n_legs, 3)`` (world), zero for swing legs.
        footholds: the foot position used at each (k, i) ``(N, n_legs, 3)``.
        reference: desired states at steps 0..N.
        limits: force limits of the robot on the surface: one frame, or one per (k, i)
            from the terrain under each foothold.
        surface_frame: ``S = [t₁ t₂ n]`` ``(3, 3)``, the frame the reference is written in
            (a surface-frame MPC's state frame); None takes the limits' frame, which must
            then be one frame.
    """

    contact: np.ndarray
    lever: np.ndarray
    footholds: np.ndarray
    reference: Reference
    limits: ForceLimits
    surface_frame: np.ndarray | None = None

    def __post_init__(self) -> None:
        contact = np.asarray(self.contact)
        if contact.ndim != 2:
            raise ValueError(f"contact must be (N, n_legs), got shape {contact.shape}")
        if contact.dtype != bool:
            # 0/1 flags mean what they say; anything else is an error, not fancy indexing
            if not np.all(np.isin(contact, (0, 1))):
                raise ValueError(f"contact must hold stance flags (bool or 0/1), got {contact}")
            contact = contact.astype(bool)
        object.__setattr__(self, "contact", contact)
        n, n_legs = contact.shape
        for name in ("lever", "footholds"):
            shape = np.shape(getattr(self, name))
            if shape != (n, n_legs, 3):
                raise ValueError(f"problem {name} has shape {shape}, expected {(n, n_legs, 3)}")
        if self.surface_frame is None:
            if np.shape(self.limits.frame) != (3, 3):
                raise ValueError(
                    "problem surface_frame is needed when the limits hold a frame per contact "
                    f"point (shape {np.shape(self.limits.frame)})"
                )
            object.__setattr__(self, "surface_frame", np.asarray(self.limits.frame))
        ref = self.reference
        for name, shape in (("R", (n + 1, 3, 3)), ("w", (n + 1, 3)), ("p", (n + 1, 3)),
                            ("v", (n + 1, 3))):  # fmt: skip
            if np.shape(getattr(ref, name)) != shape:
                raise ValueError(
                    f"reference {name} has shape {np.shape(getattr(ref, name))}, expected {shape}"
                )

    def validate(self, n_legs: int, horizon: int) -> None:
        """``ValueError`` unless the schedule is ``(horizon, n_legs)`` and every array finite."""
        if self.contact.shape != (horizon, n_legs):
            raise ValueError(
                f"contact schedule has shape {self.contact.shape}, expected {(horizon, n_legs)}"
            )
        for name in ("lever", "footholds"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"problem {name} is not finite")
        for name in ("R", "w", "p", "v"):
            if not np.all(np.isfinite(getattr(self.reference, name))):
                raise ValueError(f"reference {name} is not finite")


def _step_target(
    robot: Robot,
    normal: np.ndarray,
    hip_world: np.ndarray,
    v: np.ndarray,
    v_d: np.ndarray,
    t_stance: float,
    height: float,
    max_step: float | None,
    yaw_rate: float,
) -> np.ndarray:
    """The hip moved by the capped offset of (13), tangent to the plane of ``normal`` (a
    ``(3,)`` normal, or one per hip ``(..., 3)``); not yet on the ground."""
    n = np.asarray(normal, dtype=float)
    v = np.asarray(v, dtype=float)
    v_d = np.asarray(v_d, dtype=float)
    dv = v - v_d
    dv = dv - np.sum(dv * n, axis=-1, keepdims=True) * n
    h_g = max(height, 0.0) / 9.81
    v_cross_n = np.stack(
        [v[1] * n[..., 2] - v[2] * n[..., 1], v[2] * n[..., 0] - v[0] * n[..., 2],
         v[0] * n[..., 1] - v[1] * n[..., 0]], axis=-1,
    )  # fmt: skip
    offset = 0.5 * t_stance * v_d + math.sqrt(h_g) * dv + (h_g * yaw_rate) * v_cross_n
    offset = offset - np.sum(offset * n, axis=-1, keepdims=True) * n
    cap = 0.6 * robot.leg_length if max_step is None else max_step
    norm = np.sqrt(np.sum(offset * offset, axis=-1))
    scale = np.where(norm > cap, cap / np.where(norm > 0.0, norm, 1.0), 1.0)
    return hip_world + offset * scale[..., None]


def foothold(
    robot: Robot,
    surface: Surface,
    hip_world: np.ndarray,
    v: np.ndarray,
    v_d: np.ndarray,
    t_stance: float,
    height: float,
    max_step: float | None = None,
    yaw_rate: float = 0.0,
) -> np.ndarray:
    """Touch-down locations (13) for hips ``(..., 3)``, with the centripetal term (module
    docstring); ``v (3,)`` measured, ``v_d (..., 3)`` desired at each touch-down.

    The tangential offset from the hip is capped at ``max_step`` (m; 0.6 leg length when
    None), what a leg can reach.
    """
    target = _step_target(
        robot, surface.normal, hip_world, v, v_d, t_stance, height, max_step, yaw_rate
    )
    return surface.project(target)


def touchdown_footholds(
    robot: Robot,
    surface: Surface,
    state: BodyState,
    anchor: ReferenceAnchor,
    command: Command,
    t_stance: float,
    legs: np.ndarray,
    lead: np.ndarray,
    hip_velocity: str = "commanded",
    max_step: float | None = None,
    rotations: np.ndarray | None = None,
    terrain: Terrain | None = None,
    steps: StepReference | None = None,
) -> np.ndarray:
    """Footholds (13) ``(len(legs), 3)`` of ``legs`` touching down ``lead`` s from now.

    The hip at touch-down is the body moved along the reference path (``"commanded"``) or at
    the measured velocity (``"measured"``), turned to the desired orientation at touch-down:
    the command's heading, or ``rotations (len(legs), 3, 3)`` where given (a maneuver's R_d).
    The step (13) lies in the surface's plane, and the terrain lands it (``Terrain.land``)
    along the negated normal: on a plane or a height field it drops onto the floor, settled
    off edges and draped onto the relief.

    ``steps`` (a maneuver that turns from one face to another, :class:`StepReference`)
    replaces the hip at touch-down and its half-stance advance ``½ v_d T_st`` by the hip where
    the reference puts it at mid-stance, ``p + Δp_d + R_d h_i``; the step lies in that body's
    plane (normal ``R_d e_z``), with ``v_d`` the reference's, and lands where the ray from it
    along ``−R_d e_z`` meets the ground first (the floor or the wall).
    """
    legs = np.asarray(legs, dtype=int)
    lead = np.asarray(lead, dtype=float)
    heading = desired_rotation(surface, anchor.yaw + command.yaw_rate * lead)  # (L, 3, 3)
    R_d = heading if rotations is None else np.asarray(rotations, dtype=float)
    v_d = desired_velocity(heading, command)
    if hip_velocity == "measured":
        body = state.p + lead[:, None] * state.v
    else:
        body = state.p + path_displacement(surface, anchor.yaw, command, lead)
    n = surface.normal
    if steps is not None:
        R_d, n, v_d, t_stance = steps.R, steps.R[:, :, 2], steps.v, 0.0
        body = state.p + steps.displacement
    hips = body + np.einsum("lij,lj->li", R_d, robot.hip_array[legs])  # (L, 3)
    target = _step_target(
        robot, n, hips, state.v, v_d, t_stance, command.height, max_step, command.yaw_rate
    )
    terrain = FlatTerrain(surface) if terrain is None else terrain
    return terrain.land(target, -np.broadcast_to(n, target.shape))


def check_hip_velocity(hip_velocity: str) -> None:
    """``ValueError`` unless ``hip_velocity`` is one of :data:`HIP_VELOCITIES`."""
    if hip_velocity not in HIP_VELOCITIES:
        raise ValueError(f"unknown hip_velocity {hip_velocity!r}; valid: {list(HIP_VELOCITIES)}")


def plan(
    robot: Robot,
    gait: Gait,
    surface: Surface,
    t: float,
    state: BodyState,
    feet: np.ndarray,
    anchor: ReferenceAnchor,
    command: Command,
    horizon: int,
    dt: float,
    max_step: float | None = None,
    hip_velocity: str = "commanded",
    reference: Reference | None = None,
    terrain: Terrain | None = None,
    steps=None,
) -> MPCProblem:
    """Build the MPC problem at time ``t`` from the state and the current feet ``(n_legs, 3)``.

    ``max_step`` caps each foothold's offset from its hip and ``hip_velocity`` predicts the
    hip at touch-down (see :func:`touchdown_footholds`). ``gait`` is any contact schedule (a
    :class:`Gait` or a maneuver); ``reference`` (steps 0..N) replaces the command's, as a
    maneuver's does.

    ``terrain`` (:mod:`~so3loco.controller.terrain`; the flat surface when None) is what the
    planner knows of the ground: new footholds are draped onto it, each stance point's force
    limits are written in the contact frame of the terrain under it, and the COM reference
    rides its elevation (:func:`reference_trajectory`).

    ``steps(legs, lead) -> StepReference``: a turning maneuver's reference at the steps that
    begin ``lead`` s from now (see :func:`touchdown_footholds`); None otherwise.
    """
    check_hip_velocity(hip_velocity)
    terrain = FlatTerrain(surface) if terrain is None else terrain
    ref = reference or reference_trajectory(
        surface, anchor, command, horizon, dt, terrain, robot.hip_array
    )
    contact = gait.contact(t + dt * np.arange(horizon))  # (N, n_legs)
    p_hat = state.p + (ref.p - ref.p[0])  # (N+1, 3) planned COM
    # a stance segment starts at (k, i) when leg i is in stance at k but not at k − 1;
    # the leg in stance at k = 0 keeps its current foot
    starts = contact.copy()
    starts[1:] &= ~contact[:-1]
    starts[0] = False
    ks, legs = np.nonzero(starts)
    new = touchdown_footholds(
        robot,
        surface,
        state,
        anchor,
        command,
        gait.t_stance,
        legs,
        dt * ks,
        hip_velocity,
        max_step,
        ref.R[ks] if reference is not None else None,
        terrain,
        None if steps is None else steps(legs, dt * ks),
    )
    touchdown = np.zeros((horizon, robot.n_legs, 3))
    touchdown[ks, legs] = new
    footholds = np.zeros((horizon, robot.n_legs, 3))
    for i in range(robot.n_legs):
        foot = feet[i]
        for k in range(horizon):
            if starts[k, i]:
                foot = touchdown[k, i]
            if contact[k, i]:
                footholds[k, i] = foot
    lever = np.where(contact[..., None], footholds - p_hat[:-1, None, :], 0.0)
    limits = terrain.force_limits(robot, footholds)
    return MPCProblem(contact, lever, footholds, ref, limits, surface.frame)
