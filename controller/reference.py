"""From a command to one NMPC problem: reference trajectory, contact schedule, footholds (13).

A command is a heading-frame velocity ``(v_x, v_y)``, a yaw rate about the surface normal and
a height above the surface. The reference is written in the surface frame ``S = [t₁ t₂ n]``:

    ψ_k   = ψ₀ + ψ̇ k Δt,          R_d,k = S R_z(ψ_k)
    v_d,k = R_d,k (v_x, v_y, 0),   w_d,k = S (0, 0, ψ̇)   (world)
    p_d,k = p_d,0 + Σ_{j<k} v_d,j Δt

``p_d,0`` is the reference anchor: the env integrates the command into it each period, with
its tangential offset from the robot capped (``ReferenceAnchor.follow``) so a large push
does not leave a far-away target.

Footholds (13): for a stance segment of leg i that starts at step k_td,

    p_f = p_h + ½ v_d T_st + sqrt(h / g) (v − v_d),   projected onto the surface,

with ``p_h`` the hip on the planned body at k_td. A leg already in stance keeps its foot.
The lever arms ``r_ik = p_f − p̂_k`` use the planned COM ``p̂_k = p₀ + (p_d,k − p_d,0)``
(reference displacement from the measured position) and are fixed for the solve.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .dynamics import BodyState
from .gaits import Gait
from .robots import Robot
from .surface import ForceLimits, Surface

__all__ = ["Command", "ReferenceAnchor", "Reference", "MPCProblem", "plan", "foothold"]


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


@dataclass
class ReferenceAnchor:
    """The reference's current point: COM position ``p`` (world) and heading ``yaw``."""

    p: np.ndarray
    yaw: float

    def advance(self, surface: Surface, command: Command, dt: float) -> None:
        """Integrate the command over one period."""
        rot = surface.frame @ _rot_z(self.yaw)
        self.p = self.p + dt * rot @ np.array([command.vx, command.vy, 0.0])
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


@dataclass(frozen=True)
class Reference:
    """Desired states at steps 0..N: R ``(N+1, 3, 3)``, w, p, v ``(N+1, 3)`` (world)."""

    R: np.ndarray
    w: np.ndarray
    p: np.ndarray
    v: np.ndarray


def reference_trajectory(
    surface: Surface, anchor: ReferenceAnchor, command: Command, horizon: int, dt: float
) -> Reference:
    """The reference over ``horizon`` steps from the anchor (module docstring)."""
    k = np.arange(horizon + 1)
    psi = anchor.yaw + command.yaw_rate * dt * k
    R_d = surface.frame @ _rot_z(psi)
    v_d = R_d @ np.array([command.vx, command.vy, 0.0])
    p_d = np.empty((horizon + 1, 3))
    p_d[0] = anchor.p
    p_d[1:] = anchor.p + np.cumsum(v_d[:-1] * dt, axis=0)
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
        limits: force limits of the robot on the surface.
    """

    contact: np.ndarray
    lever: np.ndarray
    footholds: np.ndarray
    reference: Reference
    limits: ForceLimits


def foothold(
    robot: Robot,
    surface: Surface,
    hip_world: np.ndarray,
    v: np.ndarray,
    v_d: np.ndarray,
    t_stance: float,
    height: float,
    max_step: float | None = None,
) -> np.ndarray:
    """Touch-down location (13) for a hip ``(3,)``.

    The tangential offset from the hip is capped at ``max_step`` (m; 0.6 leg length when
    None), what a leg can reach.
    """
    n = surface.normal
    dv = v - v_d
    dv = dv - (dv @ n) * n
    offset = 0.5 * v_d * t_stance + math.sqrt(max(height, 0.0) / 9.81) * dv
    offset = offset - (offset @ n) * n
    cap = 0.6 * robot.leg_length if max_step is None else max_step
    norm = float(np.linalg.norm(offset))
    if norm > cap:
        offset = offset * (cap / norm)
    return surface.project(hip_world + offset)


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
) -> MPCProblem:
    """Build the NMPC problem at time ``t`` from the state and the current feet ``(n_legs, 3)``.

    ``max_step`` caps each foothold's offset from its hip (see :func:`foothold`).
    """
    ref = reference_trajectory(surface, anchor, command, horizon, dt)
    contact = gait.contact(t + dt * np.arange(horizon))  # (N, n_legs)
    p_hat = state.p + (ref.p - ref.p[0])  # (N+1, 3) planned COM
    hips = robot.hip_array
    footholds = np.zeros((horizon, robot.n_legs, 3))
    for i in range(robot.n_legs):
        current = True  # the first stance segment, if it starts at k = 0, is the current foot
        foot = feet[i]
        for k in range(horizon):
            if not contact[k, i]:
                current = False
                continue
            if k == 0 or not contact[k - 1, i]:
                if not (current and k == 0):
                    hip = p_hat[k] + ref.R[k] @ hips[i]
                    foot = foothold(
                        robot,
                        surface,
                        hip,
                        state.v,
                        ref.v[k],
                        gait.t_stance,
                        command.height,
                        max_step,
                    )
            footholds[k, i] = foot
    lever = np.where(contact[..., None], footholds - p_hat[:-1, None, :], 0.0)
    return MPCProblem(contact, lever, footholds, ref, ForceLimits.of(robot, surface))
