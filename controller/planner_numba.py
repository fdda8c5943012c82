"""The planner of :mod:`so3loco.controller.reference` on a plane, in one compiled call.

:func:`plan` and :func:`touchdown_footholds` take the arguments of the numpy functions of the
same names and return what they return. On a plane (no terrain, or a
:class:`~so3loco.controller.terrain.FlatTerrain`) following a command, the arithmetic runs in
one numba call: the reference (``desired_rotation``, ``desired_velocity``,
``path_displacement``), the footholds (13) of the steps that begin in the horizon, the feet
held through each stance and the lever arms. Every other case — a relief, faces such as a
wall meeting the floor, a maneuver's reference or steps — is the numpy planner's, called as
it is.

The numpy planner stays the readable reference: ``tests/test_planner_numba.py`` holds this
one to it (every array to 1e-12) over recorded closed-loop states of every robot, gait and
surface, at both hip-velocity rules and with turning commands; a closed loop with this
planner stays with the numpy one's.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import reference as numpy_planner
from .dynamics import BodyState
from .gaits import Gait
from .reference import Command, MPCProblem, Reference, ReferenceAnchor
from .robots import Robot
from .so3 import log_into
from .surface import Surface, plane_limits
from .terrain import FlatTerrain, Terrain

__all__ = ["plan", "touchdown_footholds", "advance_anchor", "follow_anchor", "tracking", "compiles"]


def compiles(terrain: Terrain | None, reference=None, steps=None) -> bool:
    """Whether :func:`plan` takes the compiled route for these arguments (a plane and a
    command) rather than the numpy planner's."""
    return reference is None and steps is None and (terrain is None or type(terrain) is FlatTerrain)


@njit(cache=True, inline="always")
def _heading(S, psi, out):
    """``out = S R_z(ψ)`` (3, 3)."""
    c, s = math.cos(psi), math.sin(psi)
    for r in range(3):
        out[r, 0] = S[r, 0] * c + S[r, 1] * s
        out[r, 1] = -S[r, 0] * s + S[r, 1] * c
        out[r, 2] = S[r, 2]


@njit(cache=True, inline="always")
def _arc(S, yaw, vx, vy, yaw_rate, t, out):
    """``path_displacement``: ``∫₀ᵗ v_d`` of the constant turn from heading ``yaw``."""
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


@njit(cache=True)
def _footholds(
    S, origin, p, v, yaw, vx, vy, yaw_rate, height, hips_body, legs, lead, t_stance, cap, measured
):
    """(13) on the plane for ``legs`` touching down ``lead`` s from now: ``(L, 3)``."""
    n = S[:, 2]
    L = legs.shape[0]
    out = np.empty((L, 3))
    R = np.empty((3, 3))
    body = np.empty(3)
    h_g = max(height, 0.0) / 9.81
    sq = math.sqrt(h_g)
    vxn = np.empty(3)
    vxn[0] = v[1] * n[2] - v[2] * n[1]
    vxn[1] = v[2] * n[0] - v[0] * n[2]
    vxn[2] = v[0] * n[1] - v[1] * n[0]
    for j in range(L):
        _heading(S, yaw + yaw_rate * lead[j], R)
        if measured:
            for r in range(3):
                body[r] = p[r] + lead[j] * v[r]
        else:
            _arc(S, yaw, vx, vy, yaw_rate, lead[j], body)
            for r in range(3):
                body[r] = p[r] + body[r]
        hb = hips_body[legs[j]]
        vd = np.empty(3)
        dv = np.empty(3)
        off = np.empty(3)
        for r in range(3):
            vd[r] = R[r, 0] * vx + R[r, 1] * vy
            dv[r] = v[r] - vd[r]
        dn = dv[0] * n[0] + dv[1] * n[1] + dv[2] * n[2]
        for r in range(3):
            dv[r] -= dn * n[r]
            off[r] = 0.5 * t_stance * vd[r] + sq * dv[r] + (h_g * yaw_rate) * vxn[r]
        on = off[0] * n[0] + off[1] * n[1] + off[2] * n[2]
        norm2 = 0.0
        for r in range(3):
            off[r] -= on * n[r]
            norm2 += off[r] * off[r]
        norm = math.sqrt(norm2)
        scale = cap / norm if norm > cap else 1.0
        tgt = np.empty(3)
        for r in range(3):
            hip = body[r] + R[r, 0] * hb[0] + R[r, 1] * hb[1] + R[r, 2] * hb[2]
            tgt[r] = hip + off[r] * scale
        h = (tgt[0] - origin[0]) * n[0] + (tgt[1] - origin[1]) * n[1] + (tgt[2] - origin[2]) * n[2]
        for r in range(3):
            out[j, r] = tgt[r] - h * n[r]
    return out


@njit(cache=True)
def _plan(
    S, origin, contact, p, v, feet, anchor_p, yaw, vx, vy, yaw_rate, height, hips_body,
    dt, t_stance, cap, measured,
):  # fmt: skip
    """Reference, footholds and lever arms of :func:`plan` on the plane (module docstring)."""
    N, n_legs = contact.shape
    R_d = np.empty((N + 1, 3, 3))
    w_d = np.empty((N + 1, 3))
    p_d = np.empty((N + 1, 3))
    v_d = np.empty((N + 1, 3))
    disp = np.empty(3)
    for k in range(N + 1):
        t = dt * k
        _heading(S, yaw + yaw_rate * t, R_d[k])
        _arc(S, yaw, vx, vy, yaw_rate, t, disp)
        for r in range(3):
            v_d[k, r] = R_d[k, r, 0] * vx + R_d[k, r, 1] * vy
            p_d[k, r] = anchor_p[r] + disp[r]
            w_d[k, r] = S[r, 2] * yaw_rate
    # the steps that begin in the horizon, in (k, i) order (a leg in stance at k = 0 keeps
    # its foot); start[k, i] numbers them
    start = np.full((N, n_legs), -1, dtype=np.int64)
    count = 0
    for k in range(1, N):
        for i in range(n_legs):
            if contact[k, i] and not contact[k - 1, i]:
                start[k, i] = count
                count += 1
    legs = np.empty(count, dtype=np.int64)
    lead = np.empty(count)
    for k in range(1, N):
        for i in range(n_legs):
            if start[k, i] >= 0:
                legs[start[k, i]] = i
                lead[start[k, i]] = dt * k
    new = _footholds(
        S, origin, p, v, yaw, vx, vy, yaw_rate, height, hips_body, legs, lead, t_stance,
        cap, measured,
    )  # fmt: skip
    footholds = np.zeros((N, n_legs, 3))
    lever = np.zeros((N, n_legs, 3))
    for i in range(n_legs):
        foot = feet[i].copy()
        for k in range(N):
            if start[k, i] >= 0:
                foot = new[start[k, i]].copy()
            if contact[k, i]:
                for r in range(3):
                    footholds[k, i, r] = foot[r]
                    lever[k, i, r] = foot[r] - (p[r] + (p_d[k, r] - p_d[0, r]))
    return R_d, w_d, p_d, v_d, footholds, lever


@njit(cache=True)
def _advance(S, origin, p, yaw, vx, vy, yaw_rate, height, dt):
    """``ReferenceAnchor.advance``: along the arc for ``dt``, then to ``height`` over the plane."""
    out = np.empty(3)
    _arc(S, yaw, vx, vy, yaw_rate, dt, out)
    for r in range(3):
        out[r] = p[r] + out[r]
    h = (
        (out[0] - origin[0]) * S[0, 2]
        + (out[1] - origin[1]) * S[1, 2]
        + (out[2] - origin[2]) * S[2, 2]
    )
    for r in range(3):
        out[r] = out[r] + (height - h) * S[r, 2]
    return out


@njit(cache=True)
def _tracking(S, yaw, vx, vy, R):
    R_d = np.empty((3, 3))
    _heading(S, yaw, R_d)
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


def tracking(
    surface: Surface, yaw: float, command: Command, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`so3loco.controller.reference.tracking`, compiled."""
    return _tracking(
        surface.frame, float(yaw), float(command.vx), float(command.vy),
        np.ascontiguousarray(R, dtype=float),
    )  # fmt: skip


def advance_anchor(anchor: ReferenceAnchor, surface: Surface, command: Command, dt: float):
    """:meth:`~so3loco.controller.reference.ReferenceAnchor.advance`, compiled."""
    anchor.p = _advance(
        surface.frame, surface.point, np.asarray(anchor.p, dtype=float),
        float(anchor.yaw), float(command.vx), float(command.vy), float(command.yaw_rate),
        float(command.height), float(dt),
    )  # fmt: skip
    anchor.yaw = anchor.yaw + dt * command.yaw_rate


@njit(cache=True)
def _follow(p, p_body, n, max_offset):
    """``ReferenceAnchor.follow``: ``p`` with its tangential offset from the body capped; the
    same array when it is within the cap."""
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


def follow_anchor(anchor: ReferenceAnchor, surface: Surface, p_body, max_offset: float):
    """:meth:`~so3loco.controller.reference.ReferenceAnchor.follow`, compiled."""
    anchor.p = _follow(
        np.asarray(anchor.p, dtype=float), np.asarray(p_body, dtype=float), surface.normal,
        float(max_offset),
    )  # fmt: skip


def _cap(robot: Robot, max_step: float | None) -> float:
    return 0.6 * robot.leg_length if max_step is None else float(max_step)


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
    """:func:`so3loco.controller.reference.plan`, compiled on a plane (module docstring)."""
    if not compiles(terrain, reference, steps):
        return numpy_planner.plan(
            robot, gait, surface, t, state, feet, anchor, command, horizon, dt, max_step,
            hip_velocity, reference, terrain, steps,
        )  # fmt: skip
    numpy_planner.check_hip_velocity(hip_velocity)
    contact = gait.contact(t + dt * np.arange(horizon))
    R_d, w_d, p_d, v_d, footholds, lever = _plan(
        surface.frame, surface.point, contact,
        np.asarray(state.p, dtype=float), np.asarray(state.v, dtype=float),
        np.asarray(feet, dtype=float), np.asarray(anchor.p, dtype=float), float(anchor.yaw),
        float(command.vx), float(command.vy), float(command.yaw_rate), float(command.height),
        robot.hip_array, float(dt), float(gait.t_stance), _cap(robot, max_step),
        hip_velocity == "measured",
    )  # fmt: skip
    return MPCProblem(
        contact,
        lever,
        footholds,
        Reference(R_d, w_d, p_d, v_d),
        plane_limits(robot, surface),
        surface.frame,
    )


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
    steps=None,
) -> np.ndarray:
    """:func:`so3loco.controller.reference.touchdown_footholds`, compiled on a plane."""
    if rotations is not None or not compiles(terrain, None, steps):
        return numpy_planner.touchdown_footholds(
            robot, surface, state, anchor, command, t_stance, legs, lead, hip_velocity,
            max_step, rotations, terrain, steps,
        )  # fmt: skip
    return _footholds(
        surface.frame, surface.point,
        np.asarray(state.p, dtype=float), np.asarray(state.v, dtype=float),
        float(anchor.yaw), float(command.vx), float(command.vy), float(command.yaw_rate),
        float(command.height), robot.hip_array, np.asarray(legs, dtype=np.int64),
        np.asarray(lead, dtype=float), float(t_stance), _cap(robot, max_step),
        hip_velocity == "measured",
    )  # fmt: skip
