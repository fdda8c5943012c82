"""The articulated fidelity: a trunk with three-joint legs, driven by a leg controller at 1 kHz.

The model is generated from the same :class:`Robot` the NMPC uses
(:mod:`~so3loco.envs.fidelity.generated_legs`: three-joint legs of a :class:`LegDesign`) or
read from the robot's model file (:func:`~so3loco.envs.fidelity.leg_parts.build_from_file`);
this module steps it.

Leg control, every physics step (``mj_step1``, controls, ``mj_step2``):

    stance:  τ = −J_footᵀ f                     (f the NMPC's force on the robot, world)
    swing:   τ = J_footᵀ (K_p (p_d − p) + K_d (v_d − v)) + bias    (p_d, v_d from SwingPlan)

with ``J_foot`` the 3×3 block of the foot's positional Jacobian on the leg's own joints and
``bias`` the leg's share of MuJoCo's Coriolis and gravity forces. A swinging foot that touches
the surface in the second half of its swing stops there and goes slack (early touch-down):
only the bias is compensated, so it carries no force the NMPC did not plan.
"""

from __future__ import annotations

import mujoco
import numpy as np

from so3loco.controller import BodyState, Robot, Surface
from so3loco.controller.terrain import FlatTerrain

from . import leg_period
from .generated_legs import LEG_DESIGNS, LegDesign, build_generated
from .leg_parts import build_from_file, solve_leg_ik
from .scene import bad_state_count, set_terrain, set_trunk_state, tree_inertia, trunk_state

__all__ = ["LegDesign", "ArticulatedFidelity", "LEG_ROUTES", "LEG_DESIGNS"]

LEG_ROUTES = ("compiled", "python")
"""How :class:`ArticulatedFidelity` steps a control period (:attr:`ArticulatedFidelity.route`)."""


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
            self.model, self.parts = build_generated(
                robot, surface, physics_dt, self.design, self.terrain
            )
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

    def _compiled_period(
        self, forces, contact, swing, refs, times, n_steps, joint_torque, offset
    ) -> None:
        """:meth:`simulate`'s loop as one compiled call (:func:`~so3loco.envs.fidelity.leg_period.
        leg_period`)."""
        if refs is None:
            zero = np.zeros((n_steps, self.robot.n_legs, 3))
            refs = (zero, zero)
        leg_period.leg_period(
            self.model,
            self.data,
            n_steps,
            np.ascontiguousarray(contact, dtype=np.bool_),
            np.ascontiguousarray(forces, dtype=float),
            self.parts.sites,
            self._dofs,
            self._act,
            self._jac_block,
            np.ascontiguousarray(refs[0]),
            np.ascontiguousarray(refs[1]),
            times,
            0.5 * (swing.t_lift + swing.t_land),
            self._touched,
            self.design.kp_swing,
            self.design.kd_swing,
            self.stance_bias,
            offset,
            np.asarray(self.surface.normal, dtype=float),
            np.asarray(self.surface.origin, dtype=float),
            joint_torque,
            self._motor_limit,
            self._saturated,
        )

    def _motor_ranges(self) -> np.ndarray:
        """Each actuator's range ``(n_act, 2)`` as applied now (unbounded where not limited);
        kept as ``_motor_limit`` and refreshed where :meth:`randomize` changes the ranges."""
        m = self.model
        return np.where(
            m.actuator_ctrllimited[:, None] > 0, m.actuator_ctrlrange, [-np.inf, np.inf]
        )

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
            self._compiled_period(
                forces, contact, swing, refs, times, n_steps, joint_torque, offset
            )
        else:
            self._python_period(
                forces, contact, swing, refs, times, n_steps, joint_torque, offset, terrain
            )
        ok = self._period_ok(bad0)
        if ok:
            self._touched[contact] = False  # stance legs forget their early touch-down
        return ok

    def _python_period(
        self, forces, contact, swing, refs, times, n_steps, joint_torque, offset, terrain
    ) -> None:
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
                contact,
                forces,
                jac,
                self._dofs,
                self._act,
                feet,
                heights,
                d.qvel,
                d.qfrc_bias,
                np.ascontiguousarray(p_ref),
                np.ascontiguousarray(v_ref),
                times[step],
                mid,
                self._touched,
                self.design.kp_swing,
                self.design.kd_swing,
                self.stance_bias,
                d.ctrl,
            )
            if joint_torque is not None:
                d.ctrl[self._act.ravel()] += joint_torque
            self._saturated[0] += leg_period.saturated(d.ctrl, self._act, self._motor_limit)
            mujoco.mj_step2(m, d)
