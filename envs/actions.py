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

__all__ = ["ActionMode", "ACTION_MODES"]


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
