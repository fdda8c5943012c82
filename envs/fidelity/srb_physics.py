"""One control period of the single rigid body in compiled code, MuJoCo's RK4 step by step.

The SRB fidelity holds the stance forces ``f_i`` at their footholds ``p_i`` for a period of
``n`` physics steps. Over one physics step of length ``h`` the wrench on the COM ``c`` is
constant, with ``c`` taken at the step's start::

    F = Σ f_i + F_push,        τ = Σ (p_i − c) × f_i + τ_push = M₀ − c × F_feet

(``M₀ = Σ p_i × f_i + τ_push`` is fixed over the period.) The free body then follows

    ṗ = v,   v̇ = F / m + g,   Ṙ = R ŵ,   I ẇ = Rᵀ τ − w × I w

(``w`` in the body frame, ``I = diag(inertia)``, the COM at the body origin), integrated as
MuJoCo's ``mjINT_RK4`` does: the classic tableau on ``qvel = (v world, w body)`` and on the
quaternion as a vector of R⁴ with ``q̇ = ½ q ⊗ (0, w)`` (wxyz; the exact flow keeps ‖q‖ = 1,
RK4 to its order). :func:`srb_period` does the whole period in one call; the results agree
with ``mj_step`` to rounding (``tests/test_srb_physics.py``).

What MuJoCo adds and this does not: contacts of the trunk box with the floor or the wall.
The kernel checks the box's corners against the surfaces' planes at every stage and stops
with :data:`TOUCHED` as soon as one comes within :data:`CLEARANCE` of a plane; the fidelity
then steps the rest of the period with ``mj_step``, contacts and all.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "srb_period",
    "feet_wrench",
    "reach_violations",
    "FREE",
    "TOUCHED",
    "BLOWN_UP",
    "CLEARANCE",
    "MAX_VALUE",
]

FREE, TOUCHED, BLOWN_UP = 0, 1, 2
""":func:`srb_period`'s results: done; a trunk corner near a surface; a non-finite or huge
state (MuJoCo's ``mjMAXVAL`` check, after which it resets its data)."""

CLEARANCE = 1e-4
"""Distance (m) of a trunk corner from a surface plane below which MuJoCo does the period."""

MAX_VALUE = 1e10
"""MuJoCo's ``mjMAXVAL``: a position or velocity entry beyond it is a bad state."""


@njit(cache=True, nogil=True, inline="always")
def _quat_to_mat(q, R):
    """R of the unit quaternion along ``q`` (wxyz), as MuJoCo's kinematics normalises it."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    w, x, y, z = q[0] / n, q[1] / n, q[2] / n, q[3] / n
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True, nogil=True, inline="always")
def _stage_pos(qpos0, qvel, quat_dot, h, out):
    """``out = qpos0 + h (qvel, q̇)``: MuJoCo's RK4 steps the quaternion as a vector in R⁴,
    with ``q̇ = ½ q ⊗ (0, w)`` (which keeps ‖q‖ = 1 to the method's order)."""
    for k in range(3):
        out[k] = qpos0[k] + h * qvel[k]
    for k in range(4):
        out[3 + k] = qpos0[3 + k] + h * quat_dot[k]


@njit(cache=True, nogil=True, inline="always")
def _quat_dot(q, w, out):
    """``out = ½ q ⊗ (0, w)``, ``w`` in the body frame."""
    qw, qx, qy, qz = q[3], q[4], q[5], q[6]
    wx, wy, wz = w[3], w[4], w[5]
    out[0] = 0.5 * (-qx * wx - qy * wy - qz * wz)
    out[1] = 0.5 * (qw * wx + qy * wz - qz * wy)
    out[2] = 0.5 * (qw * wy - qx * wz + qz * wx)
    out[3] = 0.5 * (qw * wz + qx * wy - qy * wx)


@njit(cache=True, nogil=True, inline="always")
def _acceleration(qpos, qvel, force, torque, mass, inertia, gravity, R, acc):
    """``acc = (v̇ world, ẇ body)`` of the free body under the world wrench (force, torque)."""
    _quat_to_mat(qpos[3:7], R)
    for k in range(3):
        acc[k] = force[k] / mass + gravity[k]
    tx = R[0, 0] * torque[0] + R[1, 0] * torque[1] + R[2, 0] * torque[2]
    ty = R[0, 1] * torque[0] + R[1, 1] * torque[1] + R[2, 1] * torque[2]
    tz = R[0, 2] * torque[0] + R[1, 2] * torque[1] + R[2, 2] * torque[2]
    wx, wy, wz = qvel[3], qvel[4], qvel[5]
    Ix, Iy, Iz = inertia[0], inertia[1], inertia[2]
    acc[3] = (tx - (wy * Iz * wz - wz * Iy * wy)) / Ix
    acc[4] = (ty - (wz * Ix * wx - wx * Iz * wz)) / Iy
    acc[5] = (tz - (wx * Iy * wy - wy * Ix * wx)) / Iz


@njit(cache=True, nogil=True, inline="always")
def _clear_of_planes(qpos, R, half, planes):
    """True when every trunk corner is at least CLEARANCE above every plane ``n·x ≥ d``."""
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            for sz in (-1.0, 1.0):
                bx, by, bz = sx * half[0], sy * half[1], sz * half[2]
                x = qpos[0] + R[0, 0] * bx + R[0, 1] * by + R[0, 2] * bz
                y = qpos[1] + R[1, 0] * bx + R[1, 1] * by + R[1, 2] * bz
                z = qpos[2] + R[2, 0] * bx + R[2, 1] * by + R[2, 2] * bz
                for j in range(planes.shape[0]):
                    n = planes[j]
                    if n[0] * x + n[1] * y + n[2] * z - n[3] < CLEARANCE:
                        return False
    return True


@njit(cache=True, nogil=True)
def feet_wrench(feet, forces, push_torque):
    """``(F, M₀)``: ``F = Σ_i f_i`` and ``M₀ = Σ_i p_i × f_i + τ_push``, each ``(3,)``, for
    forces ``(n_legs, 3)`` at the feet ``(n_legs, 3)`` (world). Held over a period, the moment
    about the COM c is ``M₀ − c × F``: only ``c × F`` changes per physics step."""
    F = np.zeros(3)
    M0 = np.empty(3)
    for k in range(3):
        M0[k] = push_torque[k]
    for i in range(forces.shape[0]):
        px, py, pz = feet[i, 0], feet[i, 1], feet[i, 2]
        fx, fy, fz = forces[i, 0], forces[i, 1], forces[i, 2]
        F[0] += fx
        F[1] += fy
        F[2] += fz
        M0[0] += py * fz - pz * fy
        M0[1] += pz * fx - px * fz
        M0[2] += px * fy - py * fx
    return F, M0


@njit(cache=True, nogil=True)
def reach_violations(feet, p, R, hips, leg_length, contact):
    """How many stance feet are farther from their hip than a leg is long:
    ``#{i : contact_i, ‖p_foot,i − (p + R h_i)‖ > leg_length}`` (1e-9 m of slack), for feet
    and hips ``(n, 3)`` (world, body frame), ``contact (n,)`` bool."""
    count = 0
    for i in range(feet.shape[0]):
        if not contact[i]:
            continue
        d2 = 0.0
        for k in range(3):
            hip = p[k] + R[k, 0] * hips[i, 0] + R[k, 1] * hips[i, 1] + R[k, 2] * hips[i, 2]
            d2 += (feet[i, k] - hip) ** 2
        if math.sqrt(d2) > leg_length + 1e-9:
            count += 1
    return count


@njit(cache=True, nogil=True)
def srb_period(
    qpos, qvel, feet_force, m0, push_force, mass, inertia, gravity, h, n_steps, half, planes
):
    """Advance ``qpos (7,)``, ``qvel (6,)`` in place by ``n_steps`` RK4 steps of ``h``.

    Args:
        feet_force: ``F_feet = Σ f_i`` (3,), world; ``m0``: ``Σ p_i × f_i + τ_push`` (3,).
        push_force: the push's force (3,), at the COM.
        mass, inertia: m and the body-frame diagonal ``(3,)``; ``gravity (3,)``.
        half: the trunk box's half sizes ``(3,)``; ``planes (k, 4)``: rows ``(n, d)`` of the
            surfaces ``n·x = d`` the box must stay clear of.

    Returns ``(status, steps)``: :data:`FREE` and ``n_steps``, or :data:`TOUCHED` /
    :data:`BLOWN_UP` and the steps done before the one where that happened (``qpos, qvel``
    are the state at its start).
    """
    force = np.empty(3)
    torque = np.empty(3)
    for k in range(3):
        force[k] = feet_force[k] + push_force[k]
    R = np.empty((3, 3))
    stage_pos = np.empty((4, 7))
    stage_vel = np.empty((4, 6))
    stage_acc = np.empty((4, 6))
    stage_qdot = np.empty((4, 4))
    a_coef = (0.5, 0.5, 1.0)
    b_coef = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)
    new_pos = np.empty(7)
    new_vel = np.empty(6)
    for step in range(n_steps):
        cx, cy, cz = qpos[0], qpos[1], qpos[2]
        fx, fy, fz = feet_force[0], feet_force[1], feet_force[2]
        torque[0] = m0[0] - (cy * fz - cz * fy)
        torque[1] = m0[1] - (cz * fx - cx * fz)
        torque[2] = m0[2] - (cx * fy - cy * fx)
        stage_pos[0, :] = qpos
        stage_vel[0, :] = qvel
        for i in range(4):
            if i > 0:  # stage i from stage i-1's derivative only (the classic tableau)
                a = a_coef[i - 1]
                _stage_pos(qpos, stage_vel[i - 1], stage_qdot[i - 1], a * h, stage_pos[i])
                for k in range(6):
                    stage_vel[i, k] = qvel[k] + a * h * stage_acc[i - 1, k]
            _quat_dot(stage_pos[i], stage_vel[i], stage_qdot[i])
            _acceleration(
                stage_pos[i], stage_vel[i], force, torque, mass, inertia, gravity, R, stage_acc[i]
            )
            if not _clear_of_planes(stage_pos[i], R, half, planes):
                return TOUCHED, step
        bad = False
        for k in range(7):
            if k < 3:
                rate = (
                    b_coef[0] * stage_vel[0, k]
                    + b_coef[1] * stage_vel[1, k]
                    + b_coef[2] * stage_vel[2, k]
                    + b_coef[3] * stage_vel[3, k]
                )
            else:
                j = k - 3
                rate = (
                    b_coef[0] * stage_qdot[0, j]
                    + b_coef[1] * stage_qdot[1, j]
                    + b_coef[2] * stage_qdot[2, j]
                    + b_coef[3] * stage_qdot[3, j]
                )
            new_pos[k] = qpos[k] + h * rate
            if not abs(new_pos[k]) <= MAX_VALUE:
                bad = True
        for k in range(6):
            new_vel[k] = qvel[k] + h * (
                b_coef[0] * stage_acc[0, k]
                + b_coef[1] * stage_acc[1, k]
                + b_coef[2] * stage_acc[2, k]
                + b_coef[3] * stage_acc[3, k]
            )
            if not abs(new_vel[k]) <= MAX_VALUE:
                bad = True
        if bad:
            return BLOWN_UP, step
        qpos[:] = new_pos
        qvel[:] = new_vel
    return FREE, n_steps
