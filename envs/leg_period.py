"""The articulated fidelity's leg controller and MuJoCo's step, one control period in one
compiled call.

:meth:`~so3loco.envs.articulated_fidelity.ArticulatedFidelity.simulate` runs, at every
physics step, ``mj_step1``, the leg controller (stance ``τ = −J_iᵀ f_i``; swing Cartesian PD
``τ = J_iᵀ (K_p (p_ref − p) + K_d (v_ref − J_i q̇)) + c_i`` with the early touch-down hold
``τ = c_i``) and ``mj_step2``. :func:`leg_period` is that loop as one numba function: MuJoCo's
C functions ``mj_step1``, ``mj_step2`` and ``mj_jacSite`` are called from compiled code
(the MuJoCo extension ships ``libmujoco``, which exports them; they are declared as numba
external functions, the model and data passed as their addresses), and the arrays the
controller reads and writes are numpy views of the ``MjData``'s own memory.

The early touch-down test asks the height of the foot above a plane (the surface, or a
terrain with no relief and no faces); over any other terrain the fidelity keeps its Python
loop. ``tests/test_articulated.py`` holds the two routes to each other.
"""

from __future__ import annotations

import glob
import os

import numpy as np
from numba import njit

__all__ = ["leg_period", "AVAILABLE"]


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


_FUNCTIONS = _load_mujoco()
AVAILABLE = _FUNCTIONS is not None
"""Whether the compiled period can run here (MuJoCo's shared library was found)."""

if AVAILABLE:
    _mj_step1, _mj_step2, _mj_jac_site = _FUNCTIONS

    @njit(cache=True)
    def _leg_period(
        m_ptr, d_ptr, n_steps, contact, forces, sites, dof0, jac, ctrl, site_xpos, qvel,
        qfrc_bias, p_ref, v_ref, times, mid, touched, kp, kd, offset, normal, origin,
        joint_torque, n_torque,
    ):  # fmt: skip
        n_legs = contact.shape[0]
        nv = qvel.shape[0]
        for step in range(n_steps):
            _mj_step1(m_ptr, d_ptr)
            for i in range(n_legs):
                _mj_jac_site(m_ptr, d_ptr, jac[i].ctypes.data, 0, sites[i])
                a = dof0[i]
                if contact[i]:
                    for c in range(3):
                        tau = 0.0
                        for r in range(3):
                            tau += -forces[i, r] * jac[i, r, a + c]
                        ctrl[3 * i + c] = tau
                    continue
                foot = np.empty(3)
                h = 0.0
                for r in range(3):
                    foot[r] = site_xpos[sites[i], r] - offset[r]
                    h += (foot[r] - origin[r]) * normal[r]
                if not touched[i] and times[step] >= mid[i] and h < 2e-3:
                    touched[i] = True
                if touched[i]:
                    for c in range(3):
                        ctrl[3 * i + c] = qfrc_bias[a + c]
                    continue
                f = np.empty(3)
                for r in range(3):
                    jv = 0.0
                    for q in range(nv):
                        jv += jac[i, r, q] * qvel[q]
                    f[r] = kp * (p_ref[step, i, r] - foot[r]) + kd * (v_ref[step, i, r] - jv)
                for c in range(3):
                    tau = 0.0
                    for r in range(3):
                        tau += f[r] * jac[i, r, a + c]
                    ctrl[3 * i + c] = tau + qfrc_bias[a + c]
            for j in range(n_torque):
                ctrl[j] += joint_torque[j]
            _mj_step2(m_ptr, d_ptr)


def leg_period(
    model, data, n_steps, contact, forces, sites, dof0, jac, p_ref, v_ref, times, mid,
    touched, kp, kd, offset, normal, origin, joint_torque,
):  # fmt: skip
    """One period of the leg controller and the physics (module docstring).

    ``contact (n_legs,)`` bool; ``forces (n_legs, 3)`` the stance forces (world); ``sites``,
    ``dof0`` each foot's site id and first leg DOF; ``jac (n_legs, 3, nv)`` scratch;
    ``p_ref, v_ref (n_steps, n_legs, 3)`` the swing references and ``times (n_steps,)`` their
    times; ``mid (n_legs,)`` each swing's middle; ``touched (n_legs,)`` the early
    touch-downs, updated in place; ``offset`` the foot radius along the normal; ``normal``,
    ``origin`` the plane the early touch-down is measured from; ``joint_torque`` the joint
    residual added to every step's torques, or None.
    """
    tau = np.zeros(0) if joint_torque is None else np.asarray(joint_torque, dtype=float)
    _leg_period(
        model._address, data._address, int(n_steps), contact, forces, sites, dof0, jac,
        data.ctrl, data.site_xpos, data.qvel, data.qfrc_bias, p_ref, v_ref, times, mid,
        touched, float(kp), float(kd), offset, normal, origin, tau, tau.shape[0],
    )  # fmt: skip
