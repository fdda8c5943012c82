"""The action modes, as data: what an action means and what the env runs for it.

Every mode's action is ``Box(-1, 1, (3 n_legs,))``, three numbers per leg.

| mode             | an action a is                              | solve every step | ids         |
|------------------|---------------------------------------------|------------------|-------------|
| "grf"            | the leg forces: the box mapped onto (14)    | no (labels only) | every id    |
| "residual"       | forces ``residual_scale f_max a`` added     | yes              | every id    |
| "joint_pd"       | joint targets ``q_nom + joint_scale a``     | no (labels only) | articulated |
| "joint_residual" | joint torques ``residual_scale τ_max a``    | yes              | articulated |

``"joint_pd"``: PD at every physics step, ``τ = joint_kp (q* − q) − joint_kd q̇``, torque
limited; ``q_nom`` is the standing pose (:attr:`ArticulatedFidelity.nominal_joints`), and a
leg's three entries are (abduction, hip, knee). ``"joint_residual"``: the NMPC's forces and
the leg controller (stance ``τ = −Jᵀ f``, swing PD) act as in ``"residual"`` with a zero
residual, and the action adds joint torques. Expert labels (``expert_labels=True``) are the
controller's forces in the ``"grf"`` space in every mode: the NMPC plans forces, and no joint
target reproduces them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from so3loco.controller.surface import leg_forces

__all__ = ["ActionMode", "ACTION_MODES", "Actuation"]

FORCE_BOUND = 1e7
"""N, far above any robot's f_max: a residual scale past it acts as it (the projection clips
any such force to the pyramid anyway, and inf would make inf − inf there)."""

_NO_BASE = np.zeros((0, 3))  # leg_forces' "no base forces": the action is the forces


@dataclass(frozen=True)
class ActionMode:
    """An action mode (module docstring).

    Attributes:
        name: the ``action_mode=`` value.
        solves: the controller solves at every step; its forces are the base the action
            adds to.
        joints: the action acts on the joints (articulated ids only).
        forces: the action is a force per leg (``"grf"``); else the controller's forces
            are the base (``"residual"``, ``"joint_residual"``) or nothing (``"joint_pd"``).
    """

    name: str
    solves: bool
    joints: bool
    forces: bool


ACTION_MODES: dict[str, ActionMode] = {
    mode.name: mode
    for mode in (
        ActionMode("grf", solves=False, joints=False, forces=True),
        ActionMode("residual", solves=True, joints=False, forces=False),
        ActionMode("joint_pd", solves=False, joints=True, forces=False),
        ActionMode("joint_residual", solves=True, joints=True, forces=False),
    )
}
"""Every ``action_mode=``, by name (module docstring)."""


@dataclass(frozen=True)
class Actuation:
    """What an action of ``mode`` makes the simulation do (module docstring).

    Attributes:
        mode: the action mode.
        f_max: the robot's f_max (N), the force residual's scale unit.
        surface_frame: ``S (3, 3)``, the frame a force residual is written in.
        residual_scale: the residual's scale, a fraction of f_max (forces) or of the torque
            limit (joints).
        joint_kp, joint_kd, joint_scale: the ``"joint_pd"`` gains and target range.
    """

    mode: ActionMode
    f_max: float
    surface_frame: np.ndarray
    residual_scale: float = 0.2
    joint_kp: float = 60.0
    joint_kd: float = 2.0
    joint_scale: float = 0.5

    @property
    def force_residual_scale(self) -> float:
        """N per unit of a force residual: ``residual_scale f_max``, at most FORCE_BOUND."""
        return min(self.residual_scale * self.f_max, FORCE_BOUND)

    def forces(self, action: np.ndarray, limits, contact: np.ndarray, base) -> np.ndarray:
        """World forces ``(n_legs, 3)`` the action asks for, projected onto (14), (15) of
        ``limits``; ``base`` is the controller's first forces (None when the mode does not
        solve). ``"joint_pd"`` asks for none: zeros.

        One compiled call (:func:`~so3loco.controller.surface.leg_forces`)."""
        n = len(contact)
        a = np.asarray(action, dtype=float).reshape(n, 3)
        mode = self.mode
        if not mode.forces and not mode.solves:  # joint targets: no planned forces
            return np.zeros((n, 3))
        if mode.forces:
            base, scale = _NO_BASE, 0.0
        else:
            base = np.asarray(base, dtype=float)
            scale = 0.0 if mode.joints else self.force_residual_scale
        fn_min, f_pull, frames = limits.per_point(n)
        return leg_forces(
            a,
            base,
            scale,
            self.surface_frame,
            np.asarray(contact, dtype=bool),
            limits.mu,
            fn_min,
            float(limits.fn_max),
            f_pull,
            frames,
        )

    def run(self, fidelity, forces, action, contact, swing, push, n_steps: int) -> bool:
        """Step ``fidelity`` ``n_steps`` physics steps with ``forces`` (the force modes) or
        the joint command of ``action``; False on a blow-up."""
        mode = self.mode
        if not mode.joints:
            return fidelity.simulate(forces, contact, swing, push, n_steps)
        a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        if mode.solves:
            torque = min(self.residual_scale, FORCE_BOUND) * fidelity.torque_limit * a
            return fidelity.simulate(forces, contact, swing, push, n_steps, joint_torque=torque)
        targets = fidelity.nominal_joints + self.joint_scale * a
        return fidelity.simulate_pd(targets, self.joint_kp, self.joint_kd, contact, push, n_steps)
