"""The single-rigid-body fidelity: the paper's simulation (section V-A) in MuJoCo.

One free body with the robot's mass and inertia; each stance foot is a massless point fixed
at its foothold, and its ground reaction force acts there: the body gets ``Σ f_i`` and
``Σ (p_foot,i − p_com) × f_i``, recomputed every physics step from the moving COM and held
over the control period. Feet are mocap spheres (visual only); the trunk box collides with
the floor (and the wall), which ends an episode.

Two routes step a period, with the same physics (``tests/test_srb_physics.py``):

* ``"compiled"`` (default): :func:`~so3loco.envs.fidelity.srb_physics.srb_period`, MuJoCo's RK4 in
  one compiled call. Where a trunk corner comes near a surface, the rest of the period is
  stepped by MuJoCo, with its contacts.
* ``"mujoco"``: ``mj_step`` per physics step, the wrench through ``xfrc_applied``.

The MuJoCo data's derived quantities (positions of bodies, the drawn feet) are brought up to
date by :meth:`SRBFidelity.sync_scene` before a frame is rendered, not every period.
"""

from __future__ import annotations

import mujoco
import numpy as np

from so3loco.controller import BodyState, Robot, Surface
from so3loco.controller.terrain import FlatTerrain

from . import srb_physics
from .scene import (
    add_surfaces,
    add_terrain,
    add_trunk,
    bad_state_count,
    collision_planes,
    new_spec,
    set_terrain,
    set_trunk_state,
    trunk_state,
)

__all__ = ["SRBFidelity", "SRB_ROUTES"]

SRB_ROUTES = ("compiled", "mujoco")
"""How :class:`SRBFidelity` steps a control period (module docstring)."""


class SRBFidelity:
    """Builds and steps the MuJoCo model of a robot as one rigid body.

    Args:
        robot: mass, inertia and body size come from it.
        surface: the contact plane; a wall adds a vertical wall geom at the plane.
        physics_dt: MuJoCo time step (s), 1 ms by default.
        route: one of :data:`SRB_ROUTES`.
        terrain: the relief on the surface (:mod:`so3loco.controller.terrain`); flat when
            None. Feet land on it, and the trunk collides with it.
        model_file: the robot's model file, when it has one; unused (the single rigid body
            is the :class:`Robot`'s, whatever the robot was read from).
    """

    name = "srb"
    follows_swing = False
    """The massless feet exert nothing in swing: the swing plan is only drawn."""

    @staticmethod
    def default_foothold_hip(robot_name: str) -> str:
        """The hip at touch-down in (13) unless an env says otherwise: moved along the
        commanded path, the paper's (a massless foot lands where (13) puts it at
        touch-down), for every robot."""
        return "commanded"

    def __init__(
        self,
        robot: Robot,
        surface: Surface,
        physics_dt: float = 1e-3,
        route: str = "compiled",
        terrain=None,
        model_file=None,
    ):
        self.robot = robot
        self.surface = surface
        self.route = route
        self.terrain = FlatTerrain(surface) if terrain is None else terrain
        self.model = self._build(robot, surface, physics_dt, self.terrain)
        self.set_terrain(self.terrain)  # the relief's elevations, into the compiled field
        self.max_step = 0.6 * robot.leg_length  # massless feet: any foothold in reach
        # the model's own (mass, inertia): what randomize scales
        self.nominal = (self.model.body_mass.copy(), self.model.body_inertia.copy())
        self.nominal_height = robot.nominal_height
        self.data = mujoco.MjData(self.model)
        self._trunk = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
        self._feet = [
            self.model.body_mocapid[
                mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, f"foot_{i}")
            ]
            for i in range(robot.n_legs)
        ]
        self._half = 0.5 * np.array(robot.body_size, dtype=float)
        self._reach = float(np.linalg.norm(self._half)) + 0.1  # 0.1 m: 4 m/s over a period
        self._planes = collision_planes(surface, self.terrain)
        self._body_constants()
        self.sampled = {"mass_scale": 1.0}  # the randomization's draws (info["privileged"])

    @staticmethod
    def _build(robot: Robot, surface: Surface, physics_dt: float, terrain) -> mujoco.MjModel:
        spec = new_spec(physics_dt, mujoco.mjtIntegrator.mjINT_RK4)
        add_surfaces(spec, surface)
        add_terrain(spec, terrain)
        world = spec.worldbody
        trunk = add_trunk(spec, robot, robot.mass)
        for i, hip in enumerate(robot.hips):
            trunk.add_geom(
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[0.03, 0, 0],
                pos=list(hip),
                contype=0,
                conaffinity=0,
                rgba=[0.9, 0.9, 0.9, 1],
            )
            foot = world.add_body(name=f"foot_{i}", mocap=True)
            foot.add_geom(
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[0.025, 0, 0],
                contype=0,
                conaffinity=0,
                rgba=[0.9, 0.3, 0.2, 1],
            )
        return spec.compile()

    def set_terrain(self, terrain) -> None:
        """A new relief of the same grid (an episode's draw), between episodes; its faces
        must be the model's."""
        if not np.array_equal(terrain.planes, self.terrain.planes):
            raise ValueError("a terrain's faces are built into the model: they cannot change")
        set_terrain(self.model, terrain)
        self.terrain = terrain

    def randomize(self, rng: np.random.Generator, rnd) -> None:
        """Apply a :class:`Randomization` (only ``mass_scale`` concerns a rigid body)."""
        mass, inertia = self.nominal
        s = 1.0 if rnd.mass_scale is None else rng.uniform(*rnd.mass_scale)
        self.sampled = {"mass_scale": float(s)}
        self.model.body_mass[self._trunk] = s * mass[self._trunk]
        self.model.body_inertia[self._trunk] = s * inertia[self._trunk]
        # MuJoCo keeps constants derived from the masses (the free body's mass matrix among
        # them): without this the payload weighs s m but accelerates as m
        mujoco.mj_setConst(self.model, self.data)
        self._body_constants()

    @property
    def route(self) -> str:
        """How a period is stepped, one of :data:`SRB_ROUTES`; settable between steps."""
        return self._route

    @route.setter
    def route(self, value: str) -> None:
        if value not in SRB_ROUTES:
            raise ValueError(f"unknown SRB route {value!r}; valid: {list(SRB_ROUTES)}")
        self._route = value

    def _body_constants(self) -> None:
        m = self.model
        self._mass = float(m.body_mass[self._trunk])
        self._inertia = m.body_inertia[self._trunk].copy()
        self._gravity = m.opt.gravity.copy()
        self._h = float(m.opt.timestep)

    # -- state ----------------------------------------------------------------------------
    def reset(self, state: BodyState, feet: np.ndarray) -> None:
        """Put the body in ``state`` and the feet at ``feet (n_legs, 3)``."""
        self._foot_pos = np.array(feet, dtype=float)
        mujoco.mj_resetData(self.model, self.data)
        set_trunk_state(self.data, state)
        mujoco.mj_forward(self.model, self.data)

    def read_state(self, whole_body: bool = False) -> BodyState:
        """Body state: R from the free joint's quaternion, w in the body frame (MuJoCo's);
        the body is the whole robot (``whole_body`` changes nothing)."""
        return trunk_state(self.data)

    def feet(self) -> np.ndarray:
        """Foot positions ``(n_legs, 3)``: stance feet stay on their footholds."""
        return self._foot_pos.copy()

    def touchdown(self, legs: np.ndarray, targets: np.ndarray) -> None:
        """Massless feet land on the terrain under their footholds (on them, where the
        planner saw the terrain)."""
        self._foot_pos[legs] = self.terrain.drape(targets)

    def sync_scene(self, contact: np.ndarray, swing) -> None:
        """Bring what a frame shows up to date: body positions, and the feet (stance feet of
        ``contact (n_legs,)`` on their footholds, swing feet along ``swing``)."""
        p_swing, _ = swing.reference(self.time)
        shown = np.where(contact[:, None], self._foot_pos, p_swing)
        for i, mocap in enumerate(self._feet):
            self.data.mocap_pos[mocap] = shown[i]
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)  # subtree_com: what a tracking camera follows

    def leg_segments(self) -> np.ndarray:
        """What a frame draws of the massless legs: each hip to its foot as shown,
        ``(n_legs, 2, 3)`` (world; after :meth:`sync_scene`)."""
        R = self.data.xmat[self._trunk].reshape(3, 3)
        hips = self.data.xpos[self._trunk] + self.robot.hip_array @ R.T
        feet = self.data.mocap_pos[self._feet]
        return np.stack([hips, feet], axis=1)

    def reach_violations(self, state: BodyState, contact: np.ndarray) -> int:
        """Stance legs whose foot is farther from its hip than the leg is long.

        Massless feet can be anywhere, so the SRB fidelity checks what a real leg could not
        do: ``‖p_foot,i − (p + R h_i)‖ > leg_length`` for a stance leg i.
        """
        return srb_physics.reach_violations(
            self._foot_pos,
            state.p,
            state.R,
            self.robot.hip_array,
            self.robot.leg_length,
            np.asarray(contact, dtype=bool),
        )

    @property
    def time(self) -> float:
        return float(self.data.time)

    # -- one control period ---------------------------------------------------------------
    def simulate(
        self, forces: np.ndarray, contact: np.ndarray, swing, push: np.ndarray, n_steps: int
    ) -> bool:
        """Hold ``forces (n_legs, 3)`` at the stance feet plus the push wrench ``(6,)``.

        The massless swing feet exert nothing (``contact`` and ``swing`` are for the
        articulated fidelity's interface; :meth:`sync_scene` draws the feet). Returns False
        when the physics produced a non-finite state (the caller ends the episode).
        """
        feet_force, m0 = srb_physics.feet_wrench(self._foot_pos, forces, push[3:])
        done = 0
        if self._route == "compiled":
            d = self.data
            # in place: the kernel writes only whole, finite steps into MuJoCo's state
            status, done = srb_physics.srb_period(
                d.qpos[:7],
                d.qvel[:6],
                feet_force,
                m0,
                push[:3],
                self._mass,
                self._inertia,
                self._gravity,
                self._h,
                n_steps,
                self._half,
                self._collision_planes(),
            )
            d.time += done * self._h
            if status == srb_physics.BLOWN_UP:
                return False
        if done < n_steps:
            return self._mujoco_steps(feet_force, m0, push[:3], n_steps - done)
        return True

    def _collision_planes(self) -> np.ndarray:
        """The surfaces' planes, and over relief a floor raised to its highest point within
        reach of the trunk this period: above every plane, the trunk touches nothing."""
        p = self.data.qpos[0:3]
        peak = self.terrain.peak(p, self._reach)
        if peak <= 0.0:
            return self._planes
        return np.vstack([self._planes, (0.0, 0.0, 1.0, peak)])

    def _mujoco_steps(self, feet_force, m0, push_force, n_steps: int) -> bool:
        """``n_steps`` of ``mj_step`` with the wrench in ``xfrc_applied`` (COM = body origin)."""
        bad0 = bad_state_count(self.data)
        fx, fy, fz = feet_force.tolist()
        m0x, m0y, m0z = m0.tolist()
        xfrc = self.data.xfrc_applied[self._trunk]
        xfrc[0:3] = (fx + push_force[0], fy + push_force[1], fz + push_force[2])
        com = self.data.qpos[0:3]
        model, data, step = self.model, self.data, mujoco.mj_step
        for _ in range(n_steps):
            cx, cy, cz = com.tolist()
            xfrc[3] = m0x - (cy * fz - cz * fy)
            xfrc[4] = m0y - (cz * fx - cx * fz)
            xfrc[5] = m0z - (cx * fy - cy * fx)
            step(model, data)
        xfrc[:] = 0.0
        # MuJoCo resets the data when the state blows up; its warning counters tell
        return bad_state_count(self.data) == bad0 and bool(
            np.all(np.isfinite(self.data.qpos)) and np.all(np.isfinite(self.data.qvel))
        )
