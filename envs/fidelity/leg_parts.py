"""Where the articulated fidelity finds a legged robot's parts in its compiled MuJoCo model,
and the model of a robot's own MJCF file with the project's scene around it.

:class:`LegParts` holds ids: the trunk, each leg's foot site, joints (their ``qpos`` and DOF
addresses) and motors, the foot geoms, the leg bodies, and where the planned point (the
robot's centre of mass at its standing pose) sits in the trunk's frame. The generated
robots (:class:`~so3loco.envs.fidelity.articulated_fidelity.ArticulatedFidelity`'s own model) and a
model file (:func:`build_from_file`) both end in one.

:func:`build_from_file` reads the MJCF with ``mujoco.MjSpec.from_file``: the robot's own
bodies, joints (ranges, damping, armature, friction loss), motors and contact settings stay
as the file has them; the time step becomes the env's, the file's planes in the world are
removed and the project's floor, wall and terrain (:mod:`.scene`) are added; each foot gets
a site at its sphere's centre (its body's origin when it has no sphere). Motors with a gear
``g ≠ 1`` are rewritten as ``g = 1`` with the ctrl range times ``g`` (the same torques), so
the leg controller writes joint torques into ``ctrl``.

:func:`solve_leg_ik` puts each foot's contact point on a target by damped Gauss–Newton on
the leg's joint angles, from the keyframe's, within the joints' ranges: the start pose for
any number of joints per leg.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .mjcf_robot import foot_sphere, in_subtree
from .scene import add_surfaces, add_terrain, dress

__all__ = ["LegParts", "build_from_file", "solve_leg_ik", "FOOT_SITE"]

FOOT_SITE = "foot_{}"
"""The name of leg i's foot site (the generated robots' and the ones added to a file)."""


@dataclass(frozen=True)
class LegParts:
    """A legged robot's parts in its compiled model (module docstring).

    Attributes:
        trunk: the free body's id.
        sites: ``(L,)`` each foot's site (at the foot sphere's centre).
        qadr, dofs, acts: ``(L, J)`` each leg's joints' ``qpos`` addresses, DOF addresses
            and motors, from the trunk down.
        foot_radius: ``(L,)`` the foot spheres' radii (m): a contact point is the site moved
            one radius against the surface's normal.
        foot_geoms: the feet's geoms (their friction is the ground's, randomized with it).
        leg_bodies: the bodies below the trunk (scaled by ``leg_mass_scale``).
        torque_limit: ``(L J,)`` each joint's torque limit (N m), from its motor's range.
        joint_range: ``(L J, 2)`` each joint's range (rad; ±π when unlimited).
        com: ``(3,)`` the planned point in the trunk frame; None at the trunk's origin.
        start_joints: ``(L J,)`` the joint angles an inverse kinematics starts from.
    """

    trunk: int
    sites: np.ndarray
    qadr: np.ndarray
    dofs: np.ndarray
    acts: np.ndarray
    foot_radius: np.ndarray
    foot_geoms: tuple[int, ...]
    leg_bodies: tuple[int, ...]
    torque_limit: np.ndarray
    joint_range: np.ndarray
    com: np.ndarray | None
    start_joints: np.ndarray

    @classmethod
    def find(
        cls,
        model,
        trunk: str,
        joints,
        actuators,
        foot_geoms,
        leg_bodies,
        foot_radius,
        com=None,
        start_joints=None,
    ) -> LegParts:
        """The parts by their names: ``joints``, ``actuators`` one list per leg (equally
        many; ``actuators`` None: each joint's motor), the foot sites named
        :data:`FOOT_SITE`."""

        def ids(kind, names):
            out = np.array([mujoco.mj_name2id(model, kind, n) for n in names], dtype=np.int64)
            missing = [n for n, i in zip(names, out, strict=True) if i < 0]
            if missing:
                raise ValueError(f"the model has no {kind.name[6:].lower()} {missing}")
            return out

        lengths = {len(leg) for leg in joints}
        if len(lengths) != 1:
            raise ValueError(f"every leg needs as many joints, got {[len(leg) for leg in joints]}")
        n = len(joints)
        joint_ids = np.array([ids(mujoco.mjtObj.mjOBJ_JOINT, leg) for leg in joints])
        if actuators is None:  # each joint's motor, by its transmission
            motor = {
                int(model.actuator_trnid[a, 0]): a
                for a in range(model.nu)
                if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
            }
            acts = np.array([[motor[int(j)] for j in leg] for leg in joint_ids])
        else:
            acts = np.array([ids(mujoco.mjtObj.mjOBJ_ACTUATOR, leg) for leg in actuators])
        sites = ids(mujoco.mjtObj.mjOBJ_SITE, [FOOT_SITE.format(i) for i in range(n)])
        flat = joint_ids.ravel()
        limited = model.jnt_limited[flat].astype(bool)
        ranges = np.where(limited[:, None], model.jnt_range[flat], [-np.pi, np.pi])
        lo, hi = model.actuator_ctrlrange[acts.ravel()].T
        limits = np.where(
            model.actuator_ctrllimited[acts.ravel()].astype(bool),
            np.minimum(np.abs(lo), np.abs(hi)),
            np.inf,
        )
        qadr = model.jnt_qposadr[joint_ids]
        return cls(
            trunk=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, trunk),
            sites=sites.astype(np.int32),
            qadr=np.ascontiguousarray(qadr, dtype=np.int64),
            dofs=np.ascontiguousarray(model.jnt_dofadr[joint_ids], dtype=np.int64),
            acts=np.ascontiguousarray(acts, dtype=np.int64),
            foot_radius=np.broadcast_to(np.asarray(foot_radius, dtype=float), (n,)).copy(),
            foot_geoms=tuple(
                int(g)
                for g in (mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f) for f in foot_geoms)
                if g >= 0
            ),
            leg_bodies=tuple(
                int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b)) for b in leg_bodies
            ),
            torque_limit=limits,
            joint_range=ranges,
            com=None if com is None else np.asarray(com, dtype=float),
            start_joints=(
                np.zeros(flat.size) if start_joints is None else np.asarray(start_joints, float)
            ),
        )

    @property
    def n_joints(self) -> int:
        """Leg joints in all (``L J``)."""
        return int(self.qadr.size)


def build_from_file(source, surface, physics_dt: float, design, terrain):
    """The compiled model of ``source`` (an :class:`~so3loco.envs.fidelity.mjcf_robot.MJCFRobot`)
    on the project's scene, and its :class:`LegParts` (module docstring)."""
    original = mujoco.MjModel.from_xml_path(source.path)
    spec = mujoco.MjSpec.from_file(source.path)
    dress(spec, physics_dt)
    for geom in list(spec.worldbody.geoms):
        if geom.type in (mujoco.mjtGeom.mjGEOM_PLANE, mujoco.mjtGeom.mjGEOM_HFIELD):
            spec.delete(geom)  # the project's floor and terrain replace the file's
    add_surfaces(spec, surface, design.ground_friction)
    add_terrain(spec, terrain, design.ground_friction, (design.contact_timeconst, 1.0))
    foot_ids = [mujoco.mj_name2id(original, mujoco.mjtObj.mjOBJ_BODY, f) for f in source.feet]
    radii = []
    for i, (name, body) in enumerate(zip(source.feet, foot_ids, strict=True)):
        centre, radius = foot_sphere(original, body)
        spec.body(name).add_site(name=FOOT_SITE.format(i), pos=centre.tolist())
        radii.append(radius)
    motors = {}
    for act in spec.actuators:
        if act.trntype == mujoco.mjtTrn.mjTRN_JOINT:
            motors[act.target] = act
    for leg in source.leg_joints:
        for joint in leg:
            act = motors[joint]
            g = float(act.gear[0])
            if g != 1.0:
                act.ctrlrange = sorted(float(x) * g for x in act.ctrlrange)
                act.gear = [1.0, 0, 0, 0, 0, 0]
    if surface.f_pull > 0:  # section V-C: stance feet pull on the wall
        for i, name in enumerate(source.feet):
            act = spec.add_actuator(
                name=f"adhesion_{i}", target=name, trntype=mujoco.mjtTrn.mjTRN_BODY
            )
            act.set_to_adhesion(surface.f_pull)
            act.ctrllimited = True
            act.ctrlrange = [0.0, 1.0]
    model = spec.compile()
    key = max(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, source.keyframe), 0)
    trunk = int(model.jnt_bodyid[0])
    joint_qadr = [
        model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)]
        for leg in source.leg_joints
        for j in leg
    ]
    feet_geoms = [
        model.geom(g).name
        for g in range(model.ngeom)
        if model.geom_bodyid[g] in set(foot_ids) and model.geom(g).name
    ]
    parts = LegParts.find(
        model,
        model.body(trunk).name,
        source.leg_joints,
        None,
        feet_geoms,
        [model.body(b).name for b in range(trunk + 1, model.nbody) if in_subtree(model, b, trunk)],
        radii,
        com=np.array(source.com_in_trunk),  # the planned point: the COM at the keyframe
        start_joints=model.key_qpos[key, joint_qadr].copy(),
    )
    return model, parts


def solve_leg_ik(
    model, data, parts: LegParts, targets: np.ndarray, iterations: int = 50, tolerance: float = 1e-7
) -> np.ndarray:
    """Joint angles ``(L J,)`` that put each foot site on ``targets (L, 3)`` (world), the
    trunk where ``data.qpos`` has it: for each leg ``q ← clip(q + Jᵀ (J Jᵀ + λ² 𝕀)⁻¹ e)``,
    ``e`` the site's error, ``J (3, J)`` its Jacobian on the leg's joints, ``λ = 10⁻³``,
    from :attr:`LegParts.start_joints`. Writes the angles into ``data.qpos``."""
    qadr, dofs = parts.qadr, parts.dofs
    low, high = parts.joint_range.reshape(*qadr.shape, 2).transpose(2, 0, 1)
    data.qpos[qadr.ravel()] = parts.start_joints
    jac = np.zeros((3, model.nv))
    damping = 1e-6 * np.eye(3)
    for _ in range(iterations):
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        errors = targets - data.site_xpos[parts.sites]
        if np.max(np.abs(errors)) < tolerance:
            break
        for i in range(qadr.shape[0]):
            mujoco.mj_jacSite(model, data, jac, None, int(parts.sites[i]))
            J = jac[:, dofs[i]]
            step = J.T @ np.linalg.solve(J @ J.T + damping, errors[i])
            data.qpos[qadr[i]] = np.clip(data.qpos[qadr[i]] + step, low[i], high[i])
    return data.qpos[qadr.ravel()].copy()
