"""The articulated fidelity: a trunk with three-joint legs, driven by a leg controller at 1 kHz.

The model is generated with ``mujoco.MjSpec`` from the same :class:`Robot` the NMPC uses:
the trunk has the robot's mass and inertia; each hip carries an abduction joint (body x), a
hip joint (body y) and a knee (y), two links of half the leg length and a point-like foot
sphere with the robot's friction. Legs add ``leg_mass_fraction`` of the trunk's mass, so the
single-rigid-body model the NMPC uses is close to, but not exactly, the simulated robot.

Leg control, every physics step (``mj_step1``, controls, ``mj_step2``):

    stance:  τ = −J_footᵀ f                     (f the NMPC's force on the robot, world)
    swing:   τ = J_footᵀ (K_p (p_d − p) + K_d (v_d − v)) + bias    (p_d, v_d from SwingPlan)

with ``J_foot`` the 3×3 block of the foot's positional Jacobian on the leg's own joints and
``bias`` the leg's share of MuJoCo's Coriolis and gravity forces. A swinging foot that touches
the surface in the second half of its swing stops there and goes slack (early touch-down):
only the bias is compensated, so it carries no force the NMPC did not plan.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from so3loco.controller import BodyState, Robot, Surface
from so3loco.controller.terrain import FlatTerrain

from . import leg_period
from .leg_parts import LegParts, build_from_file, solve_leg_ik
from .scene import (
    add_surfaces,
    add_terrain,
    add_trunk,
    bad_state_count,
    new_spec,
    set_terrain,
    set_trunk_state,
    tree_inertia,
    trunk_state,
)

__all__ = ["LegDesign", "ArticulatedFidelity", "LEG_ROUTES", "LEG_DESIGNS"]

_JOINTS = ("abduct", "hip", "knee")  # the generated legs' joints, from the trunk down

LEG_ROUTES = ("compiled", "python")
"""How :class:`ArticulatedFidelity` steps a control period (:attr:`ArticulatedFidelity.route`)."""


@dataclass(frozen=True)
class LegDesign:
    """What the articulated model adds to a :class:`Robot` (all legs alike).

    Attributes:
        leg_mass_fraction: mass of all legs together, a fraction of the robot's mass (the
            trunk gets the rest, so the total is the NMPC's m; the inertia is the trunk's).
        foot_radius: foot sphere radius (m).
        torque_limit: joint torque limit, a fraction of ``f_max · leg_length`` (N m).
        damping, armature: joint damping (N m s/rad) and rotor armature (kg m²).
        kp_swing, kd_swing: Cartesian swing gains (N/m, N s/m).
        max_step: cap on a foothold's offset from its hip, a fraction of the leg length (a
            leg standing at 0.78 of its length reaches √(1 − 0.78²) ≈ 0.63 of it sideways).
        stand: the commanded standing height, at most this fraction of the leg length (legs
            at 0.88 of their length, the SRB robots' height, straighten in every bounce).
        ground_friction: MuJoCo's (elliptic) friction coefficient of floor, wall and feet;
            1.0 contains the NMPC's pyramid |f_x|, |f_y| ≤ 0.6 f_z, whose corners reach 0.85.
        contact_timeconst: the feet's contact time constant (s); MuJoCo's 0.02 lets a loaded
            foot sink about a centimetre.
        hip_range: the hip joint's range ``(−hip_range, hip_range)`` (rad).
        knee_range: the knee's range (rad; negative bends it).
        whole_body_inertia: the trunk gets the robot's inertia less the legs' share at the
            standing pose (so the whole robot's is the NMPC's, as the masses are split), not
            the robot's inertia itself.
        foothold_hip: the hip at touch-down in (13) when the env does not say: moved along
            the ``"commanded"`` path (the paper's) or at the ``"measured"`` velocity. A swing
            foot here is aimed every period, up to ``T_swing`` ahead; moved at the commanded
            velocity, a body slower than its command sets its feet ahead of where its hips
            will be and brakes on them. A robot with feet fore and aft of its COM holds its
            pitch and speed anyway (the quadruped's orientation RMSE is 0.037 rad commanded,
            0.057 measured); point feet under the COM cannot: the biped settled at −0.3 m/s
            under any forward command, so the monopod and the biped take ``"measured"``.
    """

    leg_mass_fraction: float = 0.07
    foot_radius: float = 0.02
    torque_limit: float = 0.5
    damping: float = 0.2
    armature: float = 0.01
    kp_swing: float = 2000.0
    kd_swing: float = 40.0
    ground_friction: float = 1.0
    max_step: float = 0.35
    stand: float = 0.78
    contact_timeconst: float = 0.005
    hip_range: float = 2.0
    knee_range: tuple[float, float] = (-2.7, -0.05)
    whole_body_inertia: bool = False
    foothold_hip: str = "commanded"


LEG_DESIGNS: dict[str, LegDesign] = {
    # a pogo hopper's leg is light: each flight swings the leg under the trunk, which turns the
    # other way by the legs' share of the inertia (the NMPC plans a rigid body); with 7 % of
    # the mass in the leg the monopod drifted 0.05 m/s forward on a zero command
    "monopod": LegDesign(leg_mass_fraction=0.03, foothold_hip="measured"),
    "biped": LegDesign(foothold_hip="measured"),
    # the articulated back-flip (so3loco/QuadrupedBackflip-v0, robot quadruped_flip): without
    # any one change the flip falls or ends tilted in at least 2 of seeds 0-2 (docs/paper.md)
    "quadruped_flip": LegDesign(
        leg_mass_fraction=0.035,  # 7 %: the legs' own motion takes the push's turn from the body
        hip_range=3.0,  # the rear legs fold past ±2 rad in the push and in the landing
        knee_range=(-3.0, -0.05),
        whole_body_inertia=True,  # the flight turns the whole robot at the rate the NMPC plans
    ),
}
"""A robot's leg design by its name, where it has its own (others: :class:`LegDesign`'s
defaults)."""


class ArticulatedFidelity:
    """Builds and steps the articulated MuJoCo model of a robot.

    Args:
        robot: trunk mass, inertia, hips, leg length, friction and force limits.
        surface: the contact plane (the ground; a wall adds a wall geom).
        physics_dt: MuJoCo time step (s), 1 ms by default.
        design: leg masses, torque limits, gains.
        terrain: the relief on the surface (:mod:`so3loco.controller.terrain`); flat when
            None. The feet collide with it.
        model_file: an :class:`~so3loco.envs.fidelity.mjcf_robot.MJCFRobot`: the robot's own MJCF,
            its joints, limits, damping and motors, on the project's scene
            (:func:`~so3loco.envs.fidelity.leg_parts.build_from_file`); of ``design`` only the swing
            gains, ``max_step``, ``stand``, ``ground_friction`` and ``contact_timeconst``
            apply. None: the model is generated from ``robot`` and ``design``.
    """

    name = "articulated"
    follows_swing = True
    """The swing legs track the swing plan (Cartesian PD), every physics step."""

    @staticmethod
    def default_foothold_hip(robot_name: str) -> str:
        """The hip at touch-down in (13) unless an env says otherwise: the robot's leg
        design's (:attr:`LegDesign.foothold_hip`; a model file's robot has the default
        design)."""
        return LEG_DESIGNS.get(robot_name, LegDesign()).foothold_hip

    def __init__(
        self,
        robot: Robot,
        surface: Surface,
        physics_dt: float = 1e-3,
        design: LegDesign | None = None,
        terrain=None,
        model_file=None,
    ):
        self.robot = robot
        self.surface = surface
        self.design = design or LEG_DESIGNS.get(robot.name, LegDesign())
        self.terrain = FlatTerrain(surface) if terrain is None else terrain
        self.model_file = model_file
        """The :class:`~so3loco.envs.fidelity.mjcf_robot.MJCFRobot` the model was read from, or None
        for a model generated from the :class:`Robot`."""
        if model_file is None:
            self.model = self._build(robot, surface, physics_dt, self.design, self.terrain)
            self.parts = self._generated_parts(self.model, robot, self.design)
        else:
            self.model, self.parts = build_from_file(
                model_file, surface, physics_dt, self.design, self.terrain
            )
        self.set_terrain(self.terrain)  # the relief's elevations, into the compiled field
        self.data = mujoco.MjData(self.model)
        self._ik_data = mujoco.MjData(self.model)  # the inverse kinematics' scratch
        m, parts = self.model, self.parts
        n = robot.n_legs
        self._trunk = parts.trunk
        self._sites = [int(s) for s in parts.sites]
        self._dofs = parts.dofs  # (n, J)
        self._qadr = parts.qadr
        self._act = parts.acts
        self._com = parts.com
        self.max_step = self.design.max_step * robot.leg_length
        self.nominal_height = min(robot.nominal_height, self.design.stand * robot.leg_length)
        self._legs = list(parts.leg_bodies)
        # the geoms a foot stands on (floor, wall, relief) and the feet: the friction's geoms
        self.ground_geoms = [
            g
            for g in (
                mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
                for name in ("floor", "wall", "terrain")
            )
            if g >= 0
        ] + list(parts.foot_geoms)
        # the model's own (mass, inertia, friction, ctrlrange): what randomize scales
        self.nominal = (
            m.body_mass.copy(),
            m.body_inertia.copy(),
            m.geom_friction.copy(),
            m.actuator_ctrlrange.copy(),
        )
        self.sampled = {  # the randomization's draws (info["privileged"]); nominal until then
            "mass_scale": 1.0,
            "leg_mass_scale": 1.0,
            "friction": float(m.geom_friction[self.ground_geoms[0], 0]),
            "motor_strength": 1.0,
        }
        self._jac_block = np.zeros((n, 3, m.nv))  # the feet's Jacobians, each physics step
        self._foot_offset = parts.foot_radius[:, None] * np.asarray(surface.normal, float)
        self.route = "compiled"
        self._adhesion = (
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"adhesion_{i}") for i in range(n)]
            if surface.f_pull > 0
            else []
        )
        self._touched = np.zeros(n, dtype=bool)
        self._saturated = np.zeros(1, dtype=np.int64)
        self._motor_limit = self._motor_ranges()
        self._bad = 0
        self.stance_bias = model_file is not None
        """Stance legs compensate their own weight (:mod:`.leg_period`): a model file's."""
        # the standing pose (the joint modes' nominal): the trunk in the surface frame at the
        # nominal height, each foot on the surface under its hip
        S = surface.frame
        stand = np.asarray(surface.origin, dtype=float) + self.nominal_height * surface.normal
        feet = surface.project(stand + robot.hip_array @ S.T)
        self.nominal_joints = self.leg_ik(S, stand, feet).ravel()
        """Joint angles ``(n_joints,)`` of the standing pose (rad), leg by leg, each from the
        trunk down (the generated robots': abduction, hip, knee)."""
        pose = BodyState(S, np.zeros(3), stand, np.zeros(3))
        if model_file is None:
            self._center_mass(pose)
        if self.design.whole_body_inertia:
            self._split_inertia(pose)
        self.torque_limit = parts.torque_limit
        """Each joint's torque limit ``(n_joints,)`` (N m) before ``motor_strength``: its
        motor's range (the generated robots': ``LegDesign.torque_limit · f_max · ℓ``)."""

    def _center_mass(self, pose: BodyState) -> None:
        """Move the trunk's own centre of mass so that the whole robot's, at ``pose`` (the
        standing pose), is the trunk's origin: the point the NMPC plans for, where the
        :class:`Robot` puts its COM and measures its hips from. The legs hang their mass
        (``leg_mass_fraction``) behind and below the hips, the knees bent back: left where
        it was, the robot's COM sat 5 mm behind the planned point, a steady pitch torque of
        m g · 5 mm that a point-footed robot can answer only by braking (the biped walked
        backwards, the monopod hopped at 2/3 of its command). Two passes: the second takes up
        what the first moved (the trunk's share of the offset)."""
        m, d = self.model, self.data
        for _ in range(2):
            set_trunk_state(d, pose, self._com)
            d.qpos[self._qadr] = self.nominal_joints.reshape(self._qadr.shape)
            mujoco.mj_forward(m, d)
            R = d.xmat[self._trunk].reshape(3, 3)
            offset = R.T @ (d.subtree_com[self._trunk] - d.xpos[self._trunk])
            share = m.body_subtreemass[self._trunk] / m.body_mass[self._trunk]
            m.body_ipos[self._trunk] -= offset * share
            mujoco.mj_setConst(m, d)
        self.nominal = (m.body_mass.copy(), m.body_inertia.copy(), *self.nominal[2:])
        mujoco.mj_resetData(m, d)

    def _split_inertia(self, pose: BodyState) -> None:
        """Give the trunk the robot's inertia less the legs' share about the whole robot's
        COM at ``pose`` (the standing pose): ``I_trunk = I − (I_tree − I_trunk,own)``, body
        frame, diagonal."""
        m, d = self.model, self.data
        set_trunk_state(d, pose, self._com)
        d.qpos[self._qadr] = self.nominal_joints.reshape(self._qadr.shape)
        mujoco.mj_forward(m, d)
        R = d.xmat[self._trunk].reshape(3, 3)
        legs = R.T @ tree_inertia(m, d, self._trunk) @ R - np.diag(m.body_inertia[self._trunk])
        trunk = np.asarray(self.robot.inertia, dtype=float) - np.diag(legs)
        if np.any(trunk <= 0.0):
            raise ValueError(
                f"the legs of {self.robot.name!r} alone have more inertia "
                f"({np.diag(legs).round(3).tolist()}) than the robot ({list(self.robot.inertia)})"
            )
        m.body_inertia[self._trunk] = trunk
        mujoco.mj_setConst(m, d)
        self.nominal = (m.body_mass.copy(), m.body_inertia.copy(), *self.nominal[2:])
        mujoco.mj_resetData(m, d)

    @property
    def n_joints(self) -> int:
        """The legs' joints in all (the joint modes' action size)."""
        return self.parts.n_joints

    @staticmethod
    def _generated_parts(model, robot: Robot, design: LegDesign) -> LegParts:
        """The parts :meth:`_build` names: joints and motors ``abduct_i, hip_i, knee_i``."""
        n = robot.n_legs
        names = [[f"{j}_{i}" for j in _JOINTS] for i in range(n)]
        return LegParts.find(
            model,
            "trunk",
            names,
            names,
            [f"foot_{i}" for i in range(n)],
            [f"{part}_{i}" for i in range(n) for part in ("thigh", "shank")],
            design.foot_radius,
        )

    # -- model ----------------------------------------------------------------------------
    @staticmethod
    def _build(robot: Robot, surface: Surface, physics_dt: float, design: LegDesign, terrain):
        spec = new_spec(physics_dt, mujoco.mjtIntegrator.mjINT_EULER)
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = 10.0
        add_surfaces(spec, surface, design.ground_friction)
        add_terrain(spec, terrain, design.ground_friction, (design.contact_timeconst, 1.0))
        # the legs carry the rest of the mass, so the total is the NMPC's m
        trunk = add_trunk(spec, robot, (1.0 - design.leg_mass_fraction) * robot.mass)
        seg = 0.5 * robot.leg_length
        leg_mass = design.leg_mass_fraction * robot.mass / robot.n_legs  # total = robot.mass
        for i, hip in enumerate(robot.hips):
            thigh = trunk.add_body(name=f"thigh_{i}", pos=list(hip))
            for name, axis, rng in (
                ("abduct", [1, 0, 0], [-0.8, 0.8]),
                ("hip", [0, 1, 0], [-design.hip_range, design.hip_range]),
            ):
                thigh.add_joint(
                    name=f"{name}_{i}",
                    type=mujoco.mjtJoint.mjJNT_HINGE,
                    axis=axis,
                    range=rng,
                    limited=True,
                    damping=design.damping,
                    armature=design.armature,
                )
            _link(thigh, 0.7 * leg_mass, seg)
            shank = thigh.add_body(name=f"shank_{i}", pos=[0, 0, -seg])
            shank.add_joint(
                name=f"knee_{i}",
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=[0, 1, 0],
                range=list(design.knee_range),
                limited=True,
                damping=design.damping,
                armature=design.armature,
            )
            _link(shank, 0.3 * leg_mass, seg)
            shank.add_geom(
                name=f"foot_{i}",
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[design.foot_radius, 0, 0],
                pos=[0, 0, -seg],
                contype=1,
                conaffinity=0,
                condim=3,
                friction=[design.ground_friction, 0.005, 0.0001],
                solref=[design.contact_timeconst, 1.0],
                margin=0.005 if surface.f_pull > 0 else 0.0,  # adhesion acts within the margin
                gap=0.005 if surface.f_pull > 0 else 0.0,
                rgba=[0.9, 0.3, 0.2, 1],
                mass=0.0,
            )
            shank.add_site(name=f"foot_{i}", pos=[0, 0, -seg])
            tau = design.torque_limit * robot.f_max * robot.leg_length
            for name in ("abduct", "hip", "knee"):
                act = spec.add_actuator(
                    name=f"{name}_{i}", target=f"{name}_{i}", trntype=mujoco.mjtTrn.mjTRN_JOINT
                )
                act.set_to_motor()
                act.ctrllimited = True
                act.ctrlrange = [-tau, tau]
        if surface.f_pull > 0:
            # section V-C: stance feet pull on the wall (suction pads or magnets)
            for i in range(robot.n_legs):
                act = spec.add_actuator(
                    name=f"adhesion_{i}", target=f"shank_{i}", trntype=mujoco.mjtTrn.mjTRN_BODY
                )
                act.set_to_adhesion(surface.f_pull)
                act.ctrllimited = True
                act.ctrlrange = [0.0, 1.0]
        return spec.compile()

    def set_terrain(self, terrain) -> None:
        """A new relief of the same grid (an episode's draw), between episodes."""
        set_terrain(self.model, terrain)
        self.terrain = terrain

    def randomize(self, rng: np.random.Generator, rnd) -> None:
        """Apply a :class:`Randomization`: payload, friction, motor strength, leg mass."""
        m = self.model
        mass, inertia, friction, ctrlrange = self.nominal
        m.body_mass[:] = mass
        m.body_inertia[:] = inertia
        m.geom_friction[:] = friction
        m.actuator_ctrlrange[:] = ctrlrange
        sampled = {
            "mass_scale": 1.0,
            "leg_mass_scale": 1.0,
            "friction": float(friction[self.ground_geoms[0], 0]),
            "motor_strength": 1.0,
        }
        if rnd.mass_scale is not None:
            s = sampled["mass_scale"] = float(rng.uniform(*rnd.mass_scale))
            m.body_mass[self._trunk] *= s
            m.body_inertia[self._trunk] *= s
        if rnd.leg_mass_scale is not None:
            s = sampled["leg_mass_scale"] = float(rng.uniform(*rnd.leg_mass_scale))
            m.body_mass[self._legs] *= s
            m.body_inertia[self._legs] *= s
        if rnd.friction is not None:
            sampled["friction"] = float(rng.uniform(*rnd.friction))
            m.geom_friction[self.ground_geoms, 0] = sampled["friction"]
        if rnd.motor_strength is not None:
            s = sampled["motor_strength"] = float(rng.uniform(*rnd.motor_strength))
            joints = self._act.ravel()
            m.actuator_ctrlrange[joints] = s * ctrlrange[joints]
        self._motor_limit = self._motor_ranges()
        self.sampled = sampled
        # MuJoCo keeps constants derived from the masses: without this a scaled body weighs
        # more but accelerates as the nominal one (reset() sets the state afterwards)
        mujoco.mj_setConst(m, self.data)

    # -- state ----------------------------------------------------------------------------
    def leg_ik(self, R: np.ndarray, p: np.ndarray, feet: np.ndarray) -> np.ndarray:
        """Joint angles ``(n_legs, J)`` that put each foot's contact point on ``feet``, the
        planned point at ``p`` with orientation ``R``.

        A generated leg in closed form: in the hip frame the foot centre is ``d``; abduction
        ``a = atan2(d_y, −d_z)`` turns the leg's plane onto it, then the two equal links of
        length l reach the distance L with ``hip = φ + α``, ``knee = −2α``,
        ``cos α = L / 2l``, φ the foot's direction. A model file's legs by
        :func:`~so3loco.envs.fidelity.leg_parts.solve_leg_ik` from the keyframe's angles.
        """
        centres = feet + self._foot_offset
        if self.model_file is not None:
            data = self._ik_data
            set_trunk_state(data, BodyState(R, np.zeros(3), p, np.zeros(3)), self._com)
            return solve_leg_ik(self.model, data, self.parts, centres).reshape(self._qadr.shape)
        seg = 0.5 * self.robot.leg_length
        d = (centres - p) @ R - self.robot.hip_array  # (n, 3) body frame, from the hip
        a = np.arctan2(d[:, 1], -d[:, 2])
        z = -(np.cos(a) * -d[:, 2] + np.sin(a) * d[:, 1])  # the leg plane's vertical
        x = d[:, 0]
        L = np.clip(np.hypot(x, z), 1e-3, 2 * seg * 0.999)
        alpha = np.arccos(L / (2 * seg))
        phi = np.arctan2(-x, -z)
        return np.stack([a, phi + alpha, -2 * alpha], axis=1)

    def reset(self, state: BodyState, feet: np.ndarray) -> None:
        """Trunk in ``state``, each leg bent so its foot touches ``feet (n_legs, 3)``."""
        mujoco.mj_resetData(self.model, self.data)
        set_trunk_state(self.data, state, self._com)
        # (model.qpos0 is each hinge's zero; the standing pose comes from inverse kinematics)
        self.data.qpos[self._qadr] = self.leg_ik(np.asarray(state.R), np.asarray(state.p), feet)
        mujoco.mj_forward(self.model, self.data)
        self._touched[:] = False
        self._saturated[0] = 0
        self._bad = bad_state_count(self.data)

    def read_state(self, whole_body: bool = False) -> BodyState:
        """The planned point's state: the trunk's, moved to :attr:`LegParts.com` for a model
        file (the whole robot's COM at its standing pose, fixed in the trunk).

        ``whole_body``: the angular velocity is the whole robot's, ``w = Rᵀ I⁻¹ L`` with
        ``L`` its angular momentum and ``I`` its inertia about its COM (world frame), the
        rate it turns at once its legs turn with the trunk (as in a flight), where the
        trunk's own may be faster (legs that push still turn with the ground)."""
        state = trunk_state(self.data, self._com)
        if not whole_body:
            return state
        m, d = self.model, self.data
        for stage in (mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_comVel):
            stage(m, d)  # this state's (mj_step leaves the last step's start's)
        mujoco.mj_subtreeVel(m, d)
        L = d.subtree_angmom[self._trunk]
        w = state.R.T @ np.linalg.solve(tree_inertia(m, d, self._trunk), L)
        return BodyState(state.R, w, state.p, state.v)

    def feet(self) -> np.ndarray:
        """Contact points ``(n_legs, 3)``: foot centres moved one radius against the normal."""
        return self.data.site_xpos[self._sites] - self._foot_offset

    def touchdown(self, legs: np.ndarray, targets: np.ndarray) -> None:
        """Feet land where the swing controller put them; nothing to do."""
        self._touched[legs] = False

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles (rad) and velocities (rad/s), ``(n_joints,)`` each, leg by leg (each
        from the trunk down: abduction, hip, knee on the generated robots)."""
        return self.data.qpos[self._qadr].ravel(), self.data.qvel[self._dofs].ravel()

    def sync_scene(self, contact: np.ndarray, swing) -> None:
        """Nothing to do: ``mj_step`` keeps the positions a frame shows (as of the start of the
        last physics step, 1 ms back). Recomputing them here would change what ``feet``
        reads, so an episode would depend on whether it is rendered."""

    def leg_segments(self) -> np.ndarray:
        """Nothing to draw: the legs are bodies of the model, ``(0, 2, 3)``."""
        return np.zeros((0, 2, 3))

    def reach_violations(self, state: BodyState, contact: np.ndarray) -> int:
        """Always 0: the legs are jointed bodies, a foot cannot leave its leg's reach."""
        return 0

    @property
    def time(self) -> float:
        return float(self.data.time)

    # -- one control period ---------------------------------------------------------------
    def simulate_pd(
        self,
        targets: np.ndarray,
        kp: float,
        kd: float,
        contact: np.ndarray,
        push: np.ndarray,
        n_steps: int,
    ) -> bool:
        """Joint PD control for ``n_steps``: ``τ = K_p (q* − q) − K_d q̇`` at every physics
        step toward ``targets (3 n_legs,)`` (rad), clamped by MuJoCo to the torque limit;
        False on a blow-up. ``contact`` switches a wall's adhesion as the schedule says."""
        m, d = self.model, self.data
        xfrc = d.xfrc_applied[self._trunk]
        xfrc[:] = push
        for i, act in enumerate(self._adhesion):
            d.ctrl[act] = 1.0 if contact[i] else 0.0
        qadr, dofs, acts = self._qadr.ravel(), self._dofs.ravel(), self._act.ravel()
        bad0 = self._bad
        for _ in range(n_steps):
            d.ctrl[acts] = kp * (targets - d.qpos[qadr]) - kd * d.qvel[dofs]
            mujoco.mj_step(m, d)
        self._touched[:] = False
        return self._period_ok(bad0)

    @property
    def route(self) -> str:
        """How a period is stepped, one of :data:`LEG_ROUTES`: ``"compiled"`` (the leg
        controller and MuJoCo's step in one compiled call, :mod:`so3loco.envs.fidelity.leg_period`,
        on a plane; the Python loop elsewhere) or ``"python"``; settable between steps."""
        return self._route

    @route.setter
    def route(self, value: str) -> None:
        if value not in LEG_ROUTES:
            raise ValueError(f"unknown leg-controller route {value!r}; valid: {list(LEG_ROUTES)}")
        self._route = value

    def _compiled_period(self, forces, contact, swing, refs, times, n_steps, joint_torque,
                         offset) -> None:  # fmt: skip
        """:meth:`simulate`'s loop as one compiled call (:func:`~so3loco.envs.fidelity.leg_period.
        leg_period`)."""
        if refs is None:
            zero = np.zeros((n_steps, self.robot.n_legs, 3))
            refs = (zero, zero)
        leg_period.leg_period(
            self.model, self.data, n_steps, np.ascontiguousarray(contact, dtype=np.bool_),
            np.ascontiguousarray(forces, dtype=float), self.parts.sites, self._dofs,
            self._act, self._jac_block, np.ascontiguousarray(refs[0]),
            np.ascontiguousarray(refs[1]),
            times, 0.5 * (swing.t_lift + swing.t_land), self._touched,
            self.design.kp_swing, self.design.kd_swing, self.stance_bias, offset,
            np.asarray(self.surface.normal, dtype=float),
            np.asarray(self.surface.origin, dtype=float), joint_torque,
            self._motor_limit, self._saturated,
        )  # fmt: skip

    def _motor_ranges(self) -> np.ndarray:
        """Each actuator's range ``(n_act, 2)`` as applied now (unbounded where not limited);
        kept as ``_motor_limit`` and refreshed where :meth:`randomize` changes the ranges."""
        m = self.model
        return np.where(m.actuator_ctrllimited[:, None] > 0, m.actuator_ctrlrange,
                        [-np.inf, np.inf])  # fmt: skip

    @property
    def saturated_steps(self) -> int:
        """Physics steps since the reset in which the leg controller asked a motor for more
        than its range (MuJoCo applied the bound): 0 means every torque it asked for was
        within the limits."""
        return int(self._saturated[0])

    def _period_ok(self, bad0: int) -> bool:
        """End a period: the push off; False when MuJoCo reset the data after a blow-up in it
        (its warning count passed ``bad0``) or the state is not finite."""
        d = self.data
        d.xfrc_applied[self._trunk] = 0.0
        if bad_state_count(d) != bad0:
            return False
        return bool(np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel)))

    def simulate(
        self,
        forces: np.ndarray,
        contact: np.ndarray,
        swing,
        push: np.ndarray,
        n_steps: int,
        joint_torque: np.ndarray | None = None,
    ) -> bool:
        """Run the leg controller and the physics for ``n_steps``; False on a blow-up.

        ``push (6,)`` is the push wrench on the trunk (world force, then torque);
        ``joint_torque (n_joints,)`` (N m), when given, is added to the leg controller's
        torques at every physics step (the joint-space residual), before MuJoCo's clamp.
        """
        m, d = self.model, self.data
        xfrc = d.xfrc_applied[self._trunk]
        xfrc[:] = push  # world force at the COM, then world torque
        offset = self._foot_offset
        terrain = self.terrain
        dt = m.opt.timestep
        t0 = d.time
        # the swing references of the whole period at once: (n_steps, n_legs, 3)
        times = t0 + dt * np.arange(n_steps)
        refs = swing.reference_many(times) if (~contact).any() else None
        for i, act in enumerate(self._adhesion):
            d.ctrl[act] = 1.0 if contact[i] else 0.0
        bad0 = self._bad
        if self._route == "compiled" and leg_period.AVAILABLE and type(terrain) is FlatTerrain:
            self._compiled_period(forces, contact, swing, refs, times, n_steps, joint_torque,
                                  offset)  # fmt: skip
        else:
            self._python_period(forces, contact, swing, refs, times, n_steps, joint_torque,
                                offset, terrain)  # fmt: skip
        ok = self._period_ok(bad0)
        if ok:
            self._touched[contact] = False  # stance legs forget their early touch-down
        return ok

    def _python_period(self, forces, contact, swing, refs, times, n_steps, joint_torque,
                       offset, terrain) -> None:  # fmt: skip
        """:meth:`simulate`'s loop with MuJoCo stepped from Python and the feet's heights
        asked of the terrain (the route over a relief), the same leg controller
        (:func:`~so3loco.envs.fidelity.leg_period.leg_controls_into`) between the halves of a
        step."""
        m, d = self.model, self.data
        n = self.robot.n_legs
        contact = np.ascontiguousarray(contact, dtype=np.bool_)
        forces = np.ascontiguousarray(forces, dtype=float)
        mid = np.ascontiguousarray(0.5 * (swing.t_lift + swing.t_land), dtype=float)
        zero = np.zeros((n, 3))
        jac = self._jac_block
        for step in range(n_steps):
            mujoco.mj_step1(m, d)
            for i in range(n):
                mujoco.mj_jacSite(m, d, jac[i], None, self._sites[i])
            feet = d.site_xpos[self._sites] - offset
            heights = np.asarray(terrain.height(feet), dtype=float)
            p_ref, v_ref = (zero, zero) if refs is None else (refs[0][step], refs[1][step])
            leg_period.leg_controls_into(
                contact, forces, jac, self._dofs, self._act, feet, heights, d.qvel,
                d.qfrc_bias, np.ascontiguousarray(p_ref), np.ascontiguousarray(v_ref),
                times[step], mid, self._touched, self.design.kp_swing, self.design.kd_swing,
                self.stance_bias, d.ctrl,
            )  # fmt: skip
            if joint_torque is not None:
                d.ctrl[self._act.ravel()] += joint_torque
            self._saturated[0] += leg_period.saturated(d.ctrl, self._act, self._motor_limit)
            mujoco.mj_step2(m, d)


def _link(body, mass: float, length: float) -> None:
    """A thin rod of ``mass`` from the body origin down ``length`` (inertia at its middle)."""
    body.explicitinertial = True
    body.mass = mass
    body.ipos = [0.0, 0.0, -0.5 * length]
    side = mass * length**2 / 12 + 1e-5
    body.inertia = [side, side, 1e-5 + mass * 0.02**2 / 2]
    body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, 0, 0, 0, -length],
        size=[0.015, 0, 0],
        contype=0,
        conaffinity=0,
        rgba=[0.85, 0.85, 0.85, 1],
        mass=0.0,
    )
