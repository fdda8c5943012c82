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
(``foothold_hip="commanded"``) or at the measured velocity (``"measured"``), and turned to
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
stance point's force limits are written in the contact frame there, and the reference
follows the ground under the hips, pitched onto it (:func:`reference_trajectory`,
:func:`follow_ground`). The flat terrain answers as the
plane, bit for bit. A maneuver that turns from one face to another plans its steps from its
own reference at mid-stance (:class:`StepReference`).

Each equation is one compiled kernel (:func:`heading_into`, :func:`arc_into`,
:func:`command_reference`, :func:`step_targets` (13), :func:`holds_and_levers`); on a plane
following a command :func:`plan` runs them in one compiled call, and over a terrain or for a
maneuver it runs the same kernels with the terrain's answers (landing, elevation, contact
frames) between them.

In :func:`plan` a leg already in stance keeps its foot. The lever arms ``r_ik = p_f − p̂_k``
use the planned COM ``p̂_k = p₀ + (p_d,k − p_d,0)`` (reference displacement from the
measured position) and are fixed for the solve.

The reference over relief (:func:`follow_ground`). Over a terrain the command's reference
(level, at a height above the base plane) is moved onto the ground the feet stand on. At
each reference step k, with the heading rotation
``H_k = S R_z(ψ_k)``, the COM's point ``p_k`` and the hips ``h_i`` (body frame):

    ē_ki = Σ_j ω_j e(q_k + H_k (h_i + s_j x̂))     the ground under hip i, averaged along the
                                                    heading (the trapezoid rule ω on 7
                                                    points s_j over [−w/2, w/2])
    ē_ki ≈ c_k + g_k h_i,x                         the line through them along the heading
                                                    (least squares), of grade g_k
    θ_k  = atan g_k                                 its pitch
    R_d,k = H_k Exp(−θ_k ŷ)                         the heading pitched onto that line
    r_k  = c_k − h (1 − cos θ_k)                   the rise: the height h along its normal
    p_d,k = p_k + r_k n_S,   v_d,k += (dr/dt) n_S   (central differences over the horizon)
    w_d,k = R_d,k Log(R_d,kᵀ R_d,k+1) / Δt          (world; the last step repeats)

with ``n_S`` the base plane's normal and
``q_k`` where the body will be: the measured COM moved by the reference's displacement
``p_k − p_0`` (the reference's point leads the body by up to the anchor's cap; on a slope the
ground under the point would ask the body to stand that lead's rise too high). The height
``h`` is kept along the pitched normal, so on a grade θ the COM stands ``h cos θ`` above the
ground plane, and a rear foot a tread below the plane stays within the leg's reach.

Averaged over a window of ``w = GROUND_WINDOW`` (0.3 m, the treads of the course's stairs),
a flight of stairs is a ramp (exactly, for treads of w on a grid of w / 6: the rule then
sums one tread's whole period wherever the window lies): the reference climbs it at the
flight's pitch, each hip at the nominal height over its tread, instead of jumping a step at
each edge with the body level (whose rear legs then cannot reach their treads). A uniform
slope stays itself (the mean of a linear function over a window is its value at the middle).
The reference pitches with the ground and never rolls: height and pitch are what stairs
and slopes along the heading ask for, and rolling onto the cross-slope that rough ground
shows between the left and right hips would chase noise (a roll-and-pitch fit raised
rough ground's orientation error against its own reference by about a tenth). The
least squares are minimum-norm, so hips side by side (a biped's) and a single hip (a
monopod's) keep the body level.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from .. import so3
from ..dynamics import BodyState
from ..problem import MPCProblem, Reference
from ..robots import Robot
from ..so3 import log_into
from ..surface import Surface, plane_limits
from ..terrain import FlatTerrain, Terrain

__all__ = [
    "Command",
    "PlanSpec",
    "ReferenceAnchor",
    "StepReference",
    "FOOTHOLD_HIPS",
    "plan",
    "foothold",
    "touchdown_footholds",
    "desired_rotation",
    "desired_velocity",
    "tracking",
    "path_displacement",
    "reference_trajectory",
    "follow_ground",
    "ground_under_hips",
    "GROUND_WINDOW",
    "advance_anchor",
    "follow_anchor",
    "heading_into",
    "arc_into",
    "command_reference",
    "step_targets",
    "holds_and_levers",
]

FOOTHOLD_HIPS = ("commanded", "measured")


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


# -- the kernels --------------------------------------------------------------------------
@njit(cache=True, inline="always")
def heading_into(S, psi, out):
    """``out (3, 3) = R_d = S R_z(ψ)``."""
    c, s = math.cos(psi), math.sin(psi)
    for r in range(3):
        out[r, 0] = S[r, 0] * c + S[r, 1] * s
        out[r, 1] = -S[r, 0] * s + S[r, 1] * c
        out[r, 2] = S[r, 2]


@njit(cache=True, inline="always")
def arc_into(S, yaw, vx, vy, yaw_rate, t, out):
    """``out (3,) = ∫₀ᵗ v_d``: the exact arc of the constant turn ψ̇ from heading ``yaw``,
    ``S R_z(ψ₀) Σ(ψ̇ t) (v_x, v_y, 0)`` with ``Σ(a) = [[c1, −c2], [c2, c1]]``,
    ``c1 = sin a / ψ̇``, ``c2 = (1 − cos a) / ψ̇`` (``t I`` as ψ̇ t → 0)."""
    a = yaw_rate * t
    if abs(a) < 1e-6:
        c1, c2 = t, 0.5 * a * t
    else:
        c1 = math.sin(a) / yaw_rate
        c2 = 2.0 * math.sin(0.5 * a) ** 2 / yaw_rate
    lx, ly = c1 * vx - c2 * vy, c2 * vx + c1 * vy
    c, s = math.cos(yaw), math.sin(yaw)
    for r in range(3):
        h0 = S[r, 0] * c + S[r, 1] * s
        h1 = -S[r, 0] * s + S[r, 1] * c
        out[r] = lx * h0 + ly * h1


@njit(cache=True, inline="always")
def command_reference(S, p0, yaw, vx, vy, yaw_rate, horizon, dt):
    """The command's reference at steps 0..N from the anchor ``(p0, yaw)`` (module
    docstring): ``R_d (N+1, 3, 3)``, ``w_d``, ``p_d``, ``v_d (N+1, 3)``."""
    R_d = np.empty((horizon + 1, 3, 3))
    w_d = np.empty((horizon + 1, 3))
    p_d = np.empty((horizon + 1, 3))
    v_d = np.empty((horizon + 1, 3))
    disp = np.empty(3)
    for k in range(horizon + 1):
        t = dt * k
        heading_into(S, yaw + yaw_rate * t, R_d[k])
        arc_into(S, yaw, vx, vy, yaw_rate, t, disp)
        for r in range(3):
            v_d[k, r] = R_d[k, r, 0] * vx + R_d[k, r, 1] * vy
            p_d[k, r] = p0[r] + disp[r]
            w_d[k, r] = S[r, 2] * yaw_rate
    return R_d, w_d, p_d, v_d


@njit(cache=True, inline="always")
def command_touchdowns(S, p, v, yaw, vx, vy, yaw_rate, lead, measured):
    """Where the command puts the body at touch-downs ``lead (L,)`` s from now: ``body (L, 3)``
    (moved along the reference path, or at the measured ``v`` when ``measured``), the
    heading ``R_d (L, 3, 3)`` and ``v_d (L, 3)`` there."""
    L = lead.shape[0]
    body = np.empty((L, 3))
    R = np.empty((L, 3, 3))
    v_d = np.empty((L, 3))
    for j in range(L):
        heading_into(S, yaw + yaw_rate * lead[j], R[j])
        if measured:
            for r in range(3):
                body[j, r] = p[r] + lead[j] * v[r]
        else:
            arc_into(S, yaw, vx, vy, yaw_rate, lead[j], body[j])
            for r in range(3):
                body[j, r] += p[r]
        for r in range(3):
            v_d[j, r] = R[j, r, 0] * vx + R[j, r, 1] * vy
    return body, R, v_d


@njit(cache=True, inline="always")
def step_targets(body, R, normals, v_d, hips_body, v, t_stance, height, yaw_rate, cap):
    """(13) before landing, one step a row: the hip ``body + R h_i`` moved by the offset
    ``½ v_d T_st + sqrt(h/g) (v − v_d)_t + (h/g) ψ̇ v × n``, tangent to the plane of its
    normal and capped at ``cap`` (m). ``body, normals, v_d (L, 3)``, ``R (L, 3, 3)``,
    ``hips_body (L, 3)`` (body frame); returns ``(L, 3)``."""
    L = body.shape[0]
    out = np.empty((L, 3))
    h_g = max(height, 0.0) / 9.81
    sq = math.sqrt(h_g)
    off = np.empty(3)
    vxn = np.empty(3)
    for j in range(L):
        n = normals[j]
        dn = 0.0
        for r in range(3):
            dn += (v[r] - v_d[j, r]) * n[r]
        vxn[0] = v[1] * n[2] - v[2] * n[1]
        vxn[1] = v[2] * n[0] - v[0] * n[2]
        vxn[2] = v[0] * n[1] - v[1] * n[0]
        for r in range(3):
            dv = v[r] - v_d[j, r] - dn * n[r]
            off[r] = 0.5 * t_stance * v_d[j, r] + sq * dv + (h_g * yaw_rate) * vxn[r]
        on = off[0] * n[0] + off[1] * n[1] + off[2] * n[2]
        norm2 = 0.0
        for r in range(3):
            off[r] -= on * n[r]
            norm2 += off[r] * off[r]
        norm = math.sqrt(norm2)
        scale = cap / norm if norm > cap else 1.0
        hb = hips_body[j]
        for r in range(3):
            hip = body[j, r] + R[j, r, 0] * hb[0] + R[j, r, 1] * hb[1] + R[j, r, 2] * hb[2]
            out[j, r] = hip + off[r] * scale
    return out


@njit(cache=True, inline="always")
def stance_starts(contact):
    """The steps that begin in the horizon, in (k, leg) order (a leg in stance at k = 0
    keeps its foot): ``(index (N, L)`` numbering them, −1 elsewhere, ``ks``, ``legs``)."""
    N, n_legs = contact.shape
    index = np.full((N, n_legs), -1, dtype=np.int64)
    count = 0
    for k in range(1, N):
        for i in range(n_legs):
            if contact[k, i] and not contact[k - 1, i]:
                index[k, i] = count
                count += 1
    ks = np.empty(count, dtype=np.int64)
    legs = np.empty(count, dtype=np.int64)
    for k in range(1, N):
        for i in range(n_legs):
            if index[k, i] >= 0:
                ks[index[k, i]] = k
                legs[index[k, i]] = i
    return index, ks, legs


@njit(cache=True, inline="always")
def holds_and_levers(contact, index, new, feet, p, p_d):
    """Each stance point's foot and lever arm: a leg holds its current foot ``feet (L, 3)``
    until a step (``index``, :func:`stance_starts`) puts it at ``new[index]``; the lever arm
    ``r_ik = p_f − p̂_k`` from the planned COM ``p̂_k = p + (p_d,k − p_d,0)``, zero in swing.
    Returns ``footholds, lever (N, L, 3)``."""
    N, n_legs = contact.shape
    footholds = np.zeros((N, n_legs, 3))
    lever = np.zeros((N, n_legs, 3))
    foot = np.empty(3)
    for i in range(n_legs):
        foot[:] = feet[i]
        for k in range(N):
            if index[k, i] >= 0:
                foot[:] = new[index[k, i]]
            if contact[k, i]:
                for r in range(3):
                    footholds[k, i, r] = foot[r]
                    lever[k, i, r] = foot[r] - (p[r] + (p_d[k, r] - p_d[0, r]))
    return footholds, lever


@njit(cache=True, inline="always")
def _project_onto_plane(points, origin, n):
    out = np.empty_like(points)
    for j in range(points.shape[0]):
        h = 0.0
        for r in range(3):
            h += (points[j, r] - origin[r]) * n[r]
        for r in range(3):
            out[j, r] = points[j, r] - h * n[r]
    return out


@njit(cache=True)
def _touchdowns_on_plane(
    S,
    origin,
    p,
    v,
    yaw,
    vx,
    vy,
    yaw_rate,
    height,
    hips_body,
    legs,
    lead,
    t_stance,
    cap,
    measured,
):
    """:func:`touchdown_footholds` on the plane ``(S, origin)`` following a command: the
    targets (13) of ``legs`` touching down ``lead`` s from now, dropped onto the plane."""
    body, R, vd = command_touchdowns(S, p, v, yaw, vx, vy, yaw_rate, lead, measured)
    normals = np.empty((legs.shape[0], 3))
    hips = np.empty((legs.shape[0], 3))
    for j in range(legs.shape[0]):
        normals[j] = S[:, 2]
        hips[j] = hips_body[legs[j]]
    targets = step_targets(body, R, normals, vd, hips, v, t_stance, height, yaw_rate, cap)
    return _project_onto_plane(targets, origin, S[:, 2])


@njit(cache=True)
def _plan_on_plane(
    S,
    origin,
    contact,
    p,
    v,
    feet,
    anchor_p,
    yaw,
    vx,
    vy,
    yaw_rate,
    height,
    hips_body,
    dt,
    t_stance,
    cap,
    measured,
):
    """:func:`plan` on the plane ``(S, origin)`` following a command, in one call."""
    N = contact.shape[0]
    R_d, w_d, p_d, v_d = command_reference(S, anchor_p, yaw, vx, vy, yaw_rate, N, dt)
    index, ks, legs = stance_starts(contact)
    new = _touchdowns_on_plane(
        S,
        origin,
        p,
        v,
        yaw,
        vx,
        vy,
        yaw_rate,
        height,
        hips_body,
        legs,
        dt * ks,
        t_stance,
        cap,
        measured,
    )
    footholds, lever = holds_and_levers(contact, index, new, feet, p, p_d)
    return R_d, w_d, p_d, v_d, footholds, lever


@njit(cache=True)
def _headings(S, psi):
    out = np.empty((psi.shape[0], 3, 3))
    for j in range(psi.shape[0]):
        heading_into(S, psi[j], out[j])
    return out


@njit(cache=True)
def _arcs(S, yaw, vx, vy, yaw_rate, t):
    out = np.empty((t.shape[0], 3))
    for j in range(t.shape[0]):
        arc_into(S, yaw, vx, vy, yaw_rate, t[j], out[j])
    return out


@njit(cache=True)
def _tracking(S, yaw, vx, vy, R):
    R_d = np.empty((3, 3))
    heading_into(S, yaw, R_d)
    v_d = np.empty(3)
    for r in range(3):
        v_d[r] = R_d[r, 0] * vx + R_d[r, 1] * vy
    E = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            E[r, c] = R_d[0, r] * R[0, c] + R_d[1, r] * R[1, c] + R_d[2, r] * R[2, c]
    err = np.empty(3)
    log_into(E, err)
    return R_d, v_d, err


def _f64(a) -> np.ndarray:
    """``a`` as a C-contiguous float64 array, itself when it is one (the env's own arrays)."""
    if type(a) is np.ndarray and a.dtype == np.float64 and a.flags.c_contiguous:
        return a
    return np.ascontiguousarray(a, dtype=float)


def desired_rotation(surface: Surface, yaw) -> np.ndarray:
    """``R_d = S R_z(ψ)`` for a heading ``yaw``, scalar or ``(K,)``: ``(3, 3)`` or ``(K, 3, 3)``
    (:func:`heading_into`)."""
    yaw = np.asarray(yaw, dtype=float)
    out = _headings(surface.frame, _f64(yaw.reshape(-1)))
    return out.reshape(yaw.shape + (3, 3))


def desired_velocity(R_d: np.ndarray, command: Command) -> np.ndarray:
    """``v_d = R_d (v_x, v_y, 0)`` (world), ``(..., 3)``."""
    return R_d @ np.array([command.vx, command.vy, 0.0])


def tracking(
    surface: Surface, yaw: float, command: Command, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What a rotation ``R (3, 3)`` is tracked against: ``(R_d, v_d, Log(R_dᵀ R))``, each
    ``(3, 3)``, ``(3,)``, ``(3,)``, for the heading ``yaw`` and the ``command``."""
    return _tracking(surface.frame, float(yaw), float(command.vx), float(command.vy), _f64(R))


def path_displacement(surface: Surface, yaw: float, command: Command, t) -> np.ndarray:
    """``∫₀ᵗ v_d(s) ds`` from heading ``yaw`` for times ``t`` (scalar or ``(K,)``), world
    (:func:`arc_into`): ``(3,)`` or ``(K, 3)``."""
    t = np.asarray(t, dtype=float)
    out = _arcs(
        surface.frame,
        float(yaw),
        float(command.vx),
        float(command.vy),
        float(command.yaw_rate),
        _f64(t.reshape(-1)),
    )
    return out.reshape(t.shape + (3,))


@njit(cache=True)
def _advance(S, origin, p, yaw, vx, vy, yaw_rate, height, dt):
    out = np.empty(3)
    arc_into(S, yaw, vx, vy, yaw_rate, dt, out)
    h = 0.0
    for r in range(3):
        out[r] = p[r] + out[r]
        h += (out[r] - origin[r]) * S[r, 2]
    for r in range(3):
        out[r] = out[r] + (height - h) * S[r, 2]
    return out


@njit(cache=True)
def _follow(p, p_body, n, max_offset):
    d = np.empty(3)
    for r in range(3):
        d[r] = p[r] - p_body[r]
    dn = d[0] * n[0] + d[1] * n[1] + d[2] * n[2]
    for r in range(3):
        d[r] -= dn * n[r]
    dist = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    if dist <= max_offset:
        return p
    out = np.empty(3)
    for r in range(3):
        out[r] = p[r] - d[r] * (1.0 - max_offset / dist)
    return out


@dataclass
class ReferenceAnchor:
    """The reference's current point: COM position ``p`` (world) and heading ``yaw``."""

    p: np.ndarray
    yaw: float

    def advance(self, surface: Surface, command: Command, dt: float) -> None:
        """Move along the commanded path (the exact arc) for one period, then to the
        command's height over the surface."""
        self.p = _advance(
            surface.frame,
            surface.point,
            _f64(self.p),
            float(self.yaw),
            float(command.vx),
            float(command.vy),
            float(command.yaw_rate),
            float(command.height),
            float(dt),
        )
        self.yaw = self.yaw + dt * command.yaw_rate

    def follow(self, surface: Surface, p_body: np.ndarray, max_offset: float) -> None:
        """Cap the tangential distance between the anchor and the body at ``max_offset``."""
        self.p = _follow(_f64(self.p), _f64(p_body), surface.normal, float(max_offset))


def advance_anchor(anchor: ReferenceAnchor, surface: Surface, command: Command, dt: float):
    """``anchor.advance(surface, command, dt)``: the planners' common call."""
    anchor.advance(surface, command, dt)


def follow_anchor(anchor: ReferenceAnchor, surface: Surface, p_body, max_offset: float):
    """``anchor.follow(surface, p_body, max_offset)``: the planners' common call."""
    anchor.follow(surface, p_body, max_offset)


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


# -- the reference over relief (module docstring) -----------------------------------------
GROUND_WINDOW = 0.3
"""m: the length along the heading over which the ground under a hip is averaged."""

_SAMPLES = GROUND_WINDOW * np.linspace(-0.5, 0.5, 7)
_WEIGHTS = np.array([0.5, 1.0, 1.0, 1.0, 1.0, 1.0, 0.5]) / 6.0  # the trapezoid rule


def ground_under_hips(terrain, H: np.ndarray, q: np.ndarray, hips: np.ndarray):
    """The ground's line under the hips along the heading at each step: ``(c (K,), g (K,))``,
    its elevation at the COM and its grade (module docstring).

    ``H (K, 3, 3)``: heading rotations; ``q (K, 3)``: the COM's points; ``hips (n, 3)``.
    """
    hips = np.asarray(hips, dtype=float)
    along = hips[:, None, :] + _SAMPLES[:, None] * np.array([1.0, 0.0, 0.0])  # (n, S, 3)
    points = q[:, None, None, :] + np.einsum("kab,isb->kisa", H, along)
    e = terrain.elevation(points) @ _WEIGHTS  # (K, n)
    A = np.column_stack([np.ones(len(hips)), hips[:, 0]])
    coef = e @ np.linalg.pinv(A).T  # (K, 2): c, g
    return coef[:, 0], coef[:, 1]


def follow_ground(terrain, normal, height, R_d, w_d, p_d, v_d, hips, dt, body=None):
    """The command's reference ``R_d (K, 3, 3)``, ``w_d, p_d, v_d (K, 3)`` moved onto the
    ground under ``hips (n, 3)`` (module docstring); ``normal (3,)`` the base plane's,
    ``height`` the commanded h, ``body (3,)`` the measured COM (None: the reference's own
    points). Returns the four arrays, new."""
    q = p_d if body is None else p_d - p_d[0] + np.asarray(body, dtype=float)
    c, grade = ground_under_hips(terrain, R_d, q, hips)
    pitch = np.arctan(grade)
    R = R_d @ so3.exp(np.outer(-pitch, [0.0, 1.0, 0.0]))
    rise = c - height * (1.0 - np.cos(pitch))
    p = p_d + rise[:, None] * normal
    v, w = v_d.copy(), w_d.copy()
    if len(c) > 1:
        v += np.gradient(rise, dt)[:, None] * normal
        step = so3.log(np.einsum("kji,kjl->kil", R[:-1], R[1:]))  # Log(R_kᵀ R_k+1)
        w[:-1] = np.einsum("kij,kj->ki", R[:-1], step) / dt
        w[-1] = w[-2]
    return R, w, p, v


def reference_trajectory(
    surface: Surface,
    anchor: ReferenceAnchor,
    command: Command,
    horizon: int,
    dt: float,
    terrain: Terrain | None = None,
    hips: np.ndarray | None = None,
    body: np.ndarray | None = None,
) -> Reference:
    """The reference over ``horizon`` steps from the anchor (module docstring).

    Over a ``terrain`` with relief the reference is moved onto the ground under the hips
    ``hips (n_legs, 3)`` (body frame): raised by the ground line's elevation at the COM and pitched
    onto it, with v_d, w_d following (:func:`follow_ground`), so the height command stays a
    height above the ground the feet stand on and each hip rides its own tread on stairs.
    ``body (3,)``: the measured COM, where the ground is read (the reference's points if None).
    """
    R_d, w_d, p_d, v_d = command_reference(
        surface.frame,
        _f64(anchor.p),
        float(anchor.yaw),
        float(command.vx),
        float(command.vy),
        float(command.yaw_rate),
        int(horizon),
        float(dt),
    )
    if terrain is not None and terrain.relief and hips is not None:
        R_d, w_d, p_d, v_d = follow_ground(
            terrain,
            np.asarray(surface.normal, float),
            float(command.height),
            R_d,
            w_d,
            p_d,
            v_d,
            hips,
            dt,
            body,
        )
    return Reference(R_d, w_d, p_d, v_d)


def _cap(robot: Robot, max_step: float | None) -> float:
    return 0.6 * robot.leg_length if max_step is None else float(max_step)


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
    hip_world = np.asarray(hip_world, dtype=float)
    shape = hip_world.shape
    hips = _f64(hip_world.reshape(-1, 3))
    L = hips.shape[0]
    rows = lambda a: _f64(np.broadcast_to(a, (L, 3)))  # noqa: E731
    target = step_targets(
        hips,
        np.broadcast_to(np.eye(3), (L, 3, 3)).copy(),
        rows(surface.normal),
        rows(np.asarray(v_d, dtype=float).reshape(-1, 3)),
        np.zeros((L, 3)),
        _f64(v),
        float(t_stance),
        float(height),
        float(yaw_rate),
        _cap(robot, max_step),
    )
    return surface.project(target).reshape(shape)


def touchdown_footholds(
    robot: Robot,
    surface: Surface,
    state: BodyState,
    anchor: ReferenceAnchor,
    command: Command,
    t_stance: float,
    legs: np.ndarray,
    lead: np.ndarray,
    foothold_hip: str = "commanded",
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
    legs = np.asarray(legs, dtype=np.int64)
    lead = _f64(lead)
    measured = foothold_hip == "measured"
    if rotations is None and steps is None and (terrain is None or type(terrain) is FlatTerrain):
        return _touchdowns_on_plane(
            surface.frame,
            surface.point,
            _f64(state.p),
            _f64(state.v),
            float(anchor.yaw),
            float(command.vx),
            float(command.vy),
            float(command.yaw_rate),
            float(command.height),
            robot.hip_array,
            legs,
            lead,
            float(t_stance),
            _cap(robot, max_step),
            measured,
        )
    body, R_d, v_d = command_touchdowns(
        surface.frame,
        _f64(state.p),
        _f64(state.v),
        float(anchor.yaw),
        float(command.vx),
        float(command.vy),
        float(command.yaw_rate),
        lead,
        measured,
    )
    n = np.broadcast_to(surface.normal, (len(legs), 3))
    if rotations is not None:
        R_d = _f64(rotations)
    if steps is not None:
        R_d, n, v_d, t_stance = _f64(steps.R), steps.R[:, :, 2], _f64(steps.v), 0.0
        body = state.p + steps.displacement
    target = step_targets(
        _f64(body),
        R_d,
        _f64(n),
        v_d,
        _f64(robot.hip_array[legs]),
        _f64(state.v),
        float(t_stance),
        float(command.height),
        float(command.yaw_rate),
        _cap(robot, max_step),
    )
    terrain = FlatTerrain(surface) if terrain is None else terrain
    return terrain.land(target, -n)


def check_foothold_hip(foothold_hip: str) -> None:
    """``ValueError`` unless ``foothold_hip`` is one of :data:`FOOTHOLD_HIPS`."""
    if foothold_hip not in FOOTHOLD_HIPS:
        raise ValueError(f"unknown foothold_hip {foothold_hip!r}; valid: {list(FOOTHOLD_HIPS)}")


@dataclass(frozen=True)
class PlanSpec:
    """What :func:`plan` keeps over an episode: the robot and its contact schedule (a
    :class:`Gait` or a maneuver) on the surface, the horizon of ``horizon`` steps of ``dt``
    s (the controller's settings'), the cap ``max_step`` (m) on a foothold's offset from its
    hip (None: ``0.6 ℓ``), the foothold rule ``foothold_hip`` (:data:`FOOTHOLD_HIPS`, see
    :func:`touchdown_footholds`) and the ``terrain`` the planner knows (None: the flat
    surface). Checked when made."""

    robot: Robot
    gait: Any
    surface: Surface
    horizon: int
    dt: float
    max_step: float | None = None
    foothold_hip: str = "commanded"
    terrain: Terrain | None = None

    def __post_init__(self) -> None:
        check_foothold_hip(self.foothold_hip)
        if isinstance(self.horizon, bool) or not isinstance(self.horizon, int | np.integer):
            raise TypeError(f"horizon must be an int, got {self.horizon!r}")
        if self.horizon < 1:
            raise ValueError(f"horizon must be at least 1, got {self.horizon}")
        if not (isinstance(self.dt, int | float) and math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be a finite number > 0, got {self.dt!r}")
        if self.max_step is not None and not (math.isfinite(self.max_step) and self.max_step >= 0):
            raise ValueError(
                f"max_step must be a finite number >= 0 or None, got {self.max_step!r}"
            )


def plan(
    spec: PlanSpec,
    t: float,
    state: BodyState,
    feet: np.ndarray,
    anchor: ReferenceAnchor,
    command: Command,
    reference: Reference | None = None,
    steps=None,
) -> MPCProblem:
    """Build the MPC problem at time ``t`` from the state and the current feet ``(n_legs, 3)``
    (world; each foot's contact point on the surface, not its sphere's centre: the lever arms
    and the held footholds are these points), for the episode's :class:`PlanSpec`.

    ``spec.max_step`` caps each foothold's offset from its hip and ``spec.foothold_hip``
    predicts the hip at touch-down (see :func:`touchdown_footholds`). ``spec.gait`` is any
    contact schedule (a :class:`Gait` or a maneuver); ``reference`` (steps 0..N) replaces the
    command's, as a maneuver's does.

    ``spec.terrain`` (:mod:`~so3loco.controller.terrain`; the flat surface when None) is what
    the planner knows of the ground: new footholds are draped onto it, each stance point's
    force limits are written in the contact frame of the terrain under it, and the reference
    follows the ground under the hips, read under the measured COM
    (:func:`reference_trajectory`).

    ``steps(legs, lead) -> StepReference``: a turning maneuver's reference at the steps that
    begin ``lead`` s from now (see :func:`touchdown_footholds`); None otherwise.
    """
    robot, gait, surface, horizon, dt = spec.robot, spec.gait, spec.surface, spec.horizon, spec.dt
    max_step, foothold_hip, terrain = spec.max_step, spec.foothold_hip, spec.terrain
    contact = gait.contact(t + dt * np.arange(horizon))  # (N, n_legs)
    p, feet = _f64(state.p), _f64(feet)
    if reference is None and steps is None and (terrain is None or type(terrain) is FlatTerrain):
        R_d, w_d, p_d, v_d, footholds, lever = _plan_on_plane(
            surface.frame,
            surface.point,
            contact,
            p,
            _f64(state.v),
            feet,
            _f64(anchor.p),
            float(anchor.yaw),
            float(command.vx),
            float(command.vy),
            float(command.yaw_rate),
            float(command.height),
            robot.hip_array,
            float(dt),
            float(gait.t_stance),
            _cap(robot, max_step),
            foothold_hip == "measured",
        )
        ref = Reference(R_d, w_d, p_d, v_d)
        return MPCProblem(
            contact, lever, footholds, ref, plane_limits(robot, surface), surface.frame
        )
    terrain = FlatTerrain(surface) if terrain is None else terrain
    ref = reference or reference_trajectory(
        surface, anchor, command, horizon, dt, terrain, robot.hip_array, p
    )
    index, ks, legs = stance_starts(contact)
    new = touchdown_footholds(
        robot,
        surface,
        state,
        anchor,
        command,
        gait.t_stance,
        legs,
        dt * ks,
        foothold_hip,
        max_step,
        ref.R[ks] if reference is not None else None,
        terrain,
        None if steps is None else steps(legs, dt * ks),
    )
    footholds, lever = holds_and_levers(contact, index, _f64(new), feet, p, _f64(ref.p))
    limits = terrain.force_limits(robot, footholds)
    return MPCProblem(contact, lever, footholds, ref, limits, surface.frame)
