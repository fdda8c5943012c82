"""The articulated fidelity's leg controller, written once, and one control period of it
with MuJoCo's step in one compiled call.

At every physics step, between ``mj_step1`` and ``mj_step2``, each leg i with foot Jacobian
``J_i (3, nv)`` (MuJoCo's ``mj_jacSite``) drives its joints ``d_i`` through their actuators:

    stance:           τ = −J_i[:, d_i]ᵀ f_i (+ c[d_i])                 (f_i the NMPC's force)
    swing:            τ = J_i[:, d_i]ᵀ (K_p (p_ref − p) + K_d (v_ref − J_i q̇)) + c_i[d_i]
    early touch-down: τ = c_i[d_i]   (a swinging foot within 2 mm of the ground after its
                                      swing's middle rests there, pushing nothing unplanned)

with ``c`` MuJoCo's bias forces (Coriolis and gravity). A stance leg compensates its own
``c`` when the fidelity says so (``stance_bias``): a model file's legs, whose mass the NMPC's
forces already carry (most of Go1's mass is in its legs), would otherwise push the feet down by
their own weight on top of f and lift the robot; the generated legs (7 % of the mass) leave
it out, as their recorded results do. :func:`leg_controls_into` is that
law, for any number of joints per leg. :func:`leg_period` runs a whole period in one numba
function on a plane: MuJoCo's C functions ``mj_step1``, ``mj_step2`` and ``mj_jacSite`` are
called from compiled code (the MuJoCo extension ships ``libmujoco``, which exports them;
declared as numba external functions, the model and data passed as their addresses), and the
arrays the controller reads and writes are numpy views of the ``MjData``'s own memory. Over a
relief the fidelity steps MuJoCo from Python and asks the terrain for the feet's heights,
with the same :func:`leg_controls_into` between the two halves of each step.
"""

from __future__ import annotations

import glob
import os

import numpy as np
from numba import config as numba_config
from numba import njit

__all__ = ["leg_period", "leg_controls_into", "saturated", "AVAILABLE"]


def _load_mujoco():
    """Declare MuJoCo's ``mj_step1``, ``mj_step2`` and ``mj_jacSite`` for numba; None when
    the extension's shared library cannot be found (the Python loop serves then)."""
    import llvmlite.binding as llvm
    import mujoco
    from numba import types

    libs = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
    if not libs:
        return None
    llvm.load_library_permanently(libs[0])
    step1 = types.ExternalFunction("mj_step1", types.void(types.intp, types.intp))
    step2 = types.ExternalFunction("mj_step2", types.void(types.intp, types.intp))
    jac_site = types.ExternalFunction(
        "mj_jacSite", types.void(types.intp, types.intp, types.intp, types.intp, types.int32)
    )
    return step1, step2, jac_site


_FUNCTIONS = None if numba_config.DISABLE_JIT else _load_mujoco()
AVAILABLE = _FUNCTIONS is not None
"""Whether the compiled period can run here (MuJoCo's shared library was found, and numba
compiles: under ``NUMBA_DISABLE_JIT=1`` MuJoCo is stepped from Python around the same
:func:`leg_controls_into`)."""


@njit(cache=True)
def leg_controls_into(
    contact,
    forces,
    jac,
    leg_dofs,
    leg_acts,
    feet,
    heights,
    qvel,
    qfrc_bias,
    p_ref,
    v_ref,
    t,
    mid,
    touched,
    kp,
    kd,
    stance_bias,
    ctrl,
):
    """The leg controller at one physics step (module docstring), into ``ctrl``.

    ``contact (L,)`` bool; ``forces (L, 3)`` stance forces (world); ``jac (L, 3, nv)`` the
    feet's positional Jacobians; ``leg_dofs``, ``leg_acts (L, J)`` each leg's joints' DOF
    and actuator indices; ``feet (L, 3)`` the contact points and ``heights (L,)`` their
    heights above the ground; ``p_ref, v_ref (L, 3)`` the swing references at time ``t``;
    ``mid (L,)`` each swing's middle; ``touched (L,)`` the early touch-downs, updated here;
    ``stance_bias`` whether stance legs add their bias forces.
    """
    nv = qvel.shape[0]
    f = np.empty(3)
    for i in range(contact.shape[0]):
        if contact[i]:
            for r in range(3):
                f[r] = -forces[i, r]
        else:
            if not touched[i] and t >= mid[i] and heights[i] < 2e-3:
                touched[i] = True
            if touched[i]:
                for c in range(leg_dofs.shape[1]):
                    ctrl[leg_acts[i, c]] = qfrc_bias[leg_dofs[i, c]]
                continue
            for r in range(3):
                jv = 0.0
                for q in range(nv):
                    jv += jac[i, r, q] * qvel[q]
                f[r] = kp * (p_ref[i, r] - feet[i, r]) + kd * (v_ref[i, r] - jv)
        for c in range(leg_dofs.shape[1]):
            a = leg_dofs[i, c]
            tau = 0.0
            for r in range(3):
                tau += f[r] * jac[i, r, a]
            ctrl[leg_acts[i, c]] = tau if contact[i] and not stance_bias else tau + qfrc_bias[a]


@njit(cache=True)
def saturated(ctrl, leg_acts, limit) -> int:
    """1 when a leg motor is asked for more than its range ``limit (n_act, 2)`` allows,
    ``ctrl[a]`` outside it for an ``a`` of ``leg_acts (L, J)`` (MuJoCo then applies the
    bound), else 0."""
    for i in range(leg_acts.shape[0]):
        for c in range(leg_acts.shape[1]):
            a = leg_acts[i, c]
            if ctrl[a] < limit[a, 0] or ctrl[a] > limit[a, 1]:
                return 1
    return 0


if AVAILABLE:
    _mj_step1, _mj_step2, _mj_jac_site = _FUNCTIONS

    @njit(cache=True)
    def _leg_period(
        m_ptr,
        d_ptr,
        n_steps,
        contact,
        forces,
        sites,
        leg_dofs,
        leg_acts,
        jac,
        ctrl,
        site_xpos,
        qvel,
        qfrc_bias,
        p_ref,
        v_ref,
        times,
        mid,
        touched,
        kp,
        kd,
        stance_bias,
        offset,
        normal,
        origin,
        joint_torque,
        n_torque,
        limit,
        counts,
    ):
        n_legs = contact.shape[0]
        feet = np.empty((n_legs, 3))
        heights = np.empty(n_legs)
        for step in range(n_steps):
            _mj_step1(m_ptr, d_ptr)
            for i in range(n_legs):
                _mj_jac_site(m_ptr, d_ptr, jac[i].ctypes.data, 0, sites[i])
                h = 0.0
                for r in range(3):
                    feet[i, r] = site_xpos[sites[i], r] - offset[i, r]
                    h += (feet[i, r] - origin[r]) * normal[r]
                heights[i] = h
            leg_controls_into(
                contact,
                forces,
                jac,
                leg_dofs,
                leg_acts,
                feet,
                heights,
                qvel,
                qfrc_bias,
                p_ref[step],
                v_ref[step],
                times[step],
                mid,
                touched,
                kp,
                kd,
                stance_bias,
                ctrl,
            )
            if n_torque > 0:  # the joint residual, leg by leg in the legs' joint order
                n_joints = leg_acts.shape[1]
                for i in range(n_legs):
                    for c in range(n_joints):
                        ctrl[leg_acts[i, c]] += joint_torque[i * n_joints + c]
            counts[0] += saturated(ctrl, leg_acts, limit)
            _mj_step2(m_ptr, d_ptr)


def leg_period(
    model,
    data,
    n_steps,
    contact,
    forces,
    sites,
    leg_dofs,
    leg_acts,
    jac,
    p_ref,
    v_ref,
    times,
    mid,
    touched,
    kp,
    kd,
    stance_bias,
    offset,
    normal,
    origin,
    joint_torque,
    limit,
    counts,
):
    """One period of the leg controller and the physics on a plane (module docstring).

    ``sites (L,)`` the feet's site ids; ``jac (L, 3, nv)`` scratch; ``p_ref, v_ref
    (n_steps, L, 3)`` the swing references and ``times (n_steps,)`` their times;
    ``offset (L, 3)`` each foot's radius along the normal; ``normal``, ``origin`` the plane
    the early touch-down is measured from; ``joint_torque`` the joint residual added to
    every step's torques, or None; ``counts (1,)`` int64 gains the steps in which a motor
    was asked for more than its range ``limit (n_act, 2)`` allows (:func:`saturated`); the rest as
    :func:`leg_controls_into` takes them.
    """
    tau = np.zeros(0) if joint_torque is None else np.asarray(joint_torque, dtype=float)
    _leg_period(
        model._address,
        data._address,
        int(n_steps),
        contact,
        forces,
        sites,
        leg_dofs,
        leg_acts,
        jac,
        data.ctrl,
        data.site_xpos,
        data.qvel,
        data.qfrc_bias,
        p_ref,
        v_ref,
        times,
        mid,
        touched,
        float(kp),
        float(kd),
        bool(stance_bias),
        offset,
        normal,
        origin,
        tau,
        tau.shape[0],
        limit,
        counts,
    )
