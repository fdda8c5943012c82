"""The single-rigid-body fidelity: the paper's simulation (section V-A) in MuJoCo.

One free body with the robot's mass and inertia; each stance foot is a massless point fixed
at its foothold, and its ground reaction force acts there: the body gets ``Σ f_i`` and
``Σ (p_foot,i − p_com) × f_i`` through ``xfrc_applied``, recomputed every physics step from
the moving COM and held over the control period. Feet are mocap spheres (visual only); the
trunk box collides with the floor (and the wall), which ends an episode.
"""

from __future__ import annotations

import mujoco
import numpy as np

from so3loco.controller import BodyState, Robot, Surface
from so3loco.controller.dynamics import cross

from .scene import add_surfaces, add_trunk, bad_state_count, new_spec, set_trunk_state, trunk_state

__all__ = ["SRBFidelity"]


class SRBFidelity:
    """Builds and steps the MuJoCo model of a robot as one rigid body.

    Args:
        robot: mass, inertia and body size come from it.
        surface: the contact plane; a wall adds a vertical wall geom at the plane.
        physics_dt: MuJoCo time step (s), 1 ms by default.
    """

    name = "srb"

    def __init__(self, robot: Robot, surface: Surface, physics_dt: float = 1e-3):
        self.robot = robot
        self.surface = surface
        self.model = self._build(robot, surface, physics_dt)
        self.max_step = 0.6 * robot.leg_length  # massless feet: any foothold in reach
        self._nominal = (self.model.body_mass.copy(), self.model.body_inertia.copy())
        self.nominal_height = robot.nominal_height
        self.data = mujoco.MjData(self.model)
        self._trunk = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
        self._feet = [
            self.model.body_mocapid[
                mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, f"foot_{i}")
            ]
            for i in range(robot.n_legs)
        ]

    @staticmethod
    def _build(robot: Robot, surface: Surface, physics_dt: float) -> mujoco.MjModel:
        spec = new_spec(physics_dt, mujoco.mjtIntegrator.mjINT_RK4)
        add_surfaces(spec, surface)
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

    def randomize(self, rng: np.random.Generator, rnd) -> None:
        """Apply a :class:`Randomization` (only ``mass_scale`` concerns a rigid body)."""
        mass, inertia = self._nominal
        s = 1.0 if rnd.mass_scale is None else rng.uniform(*rnd.mass_scale)
        self.model.body_mass[self._trunk] = s * mass[self._trunk]
        self.model.body_inertia[self._trunk] = s * inertia[self._trunk]
        # MuJoCo keeps constants derived from the masses (the free body's mass matrix among
        # them): without this the payload weighs s m but accelerates as m
        mujoco.mj_setConst(self.model, self.data)

    # -- state ----------------------------------------------------------------------------
    def reset(self, state: BodyState, feet: np.ndarray) -> None:
        """Put the body in ``state`` and the feet at ``feet (n_legs, 3)``."""
        self._foot_pos = np.array(feet, dtype=float)
        mujoco.mj_resetData(self.model, self.data)
        set_trunk_state(self.data, state)
        mujoco.mj_forward(self.model, self.data)

    def read_state(self) -> BodyState:
        """Body state: R from the free joint's quaternion, w in the body frame (MuJoCo's)."""
        return trunk_state(self.data)

    def feet(self) -> np.ndarray:
        """Foot positions ``(n_legs, 3)``: stance feet stay on their footholds."""
        return self._foot_pos.copy()

    def touchdown(self, legs: np.ndarray, targets: np.ndarray) -> None:
        """Massless feet land exactly on their footholds."""
        self._foot_pos[legs] = targets

    def _show_feet(self, contact: np.ndarray, swing, t: float) -> None:
        p_swing, _ = swing.reference(t)
        shown = np.where(contact[:, None], self._foot_pos, p_swing)
        for i, mocap in enumerate(self._feet):
            self.data.mocap_pos[mocap] = shown[i]

    def reach_violations(self, state: BodyState, contact: np.ndarray) -> int:
        """Stance legs whose foot is farther from its hip than the leg is long.

        Massless feet can be anywhere, so the SRB fidelity checks what a real leg could not
        do: ``‖p_foot,i − (p + R h_i)‖ > leg_length`` for a stance leg i.
        """
        hips = state.p + self.robot.hip_array @ state.R.T
        dist = np.linalg.norm(self._foot_pos - hips, axis=1)
        return int(np.count_nonzero(contact & (dist > self.robot.leg_length + 1e-9)))

    @property
    def time(self) -> float:
        return float(self.data.time)

    # -- one control period ---------------------------------------------------------------
    def simulate(
        self, forces: np.ndarray, contact: np.ndarray, swing, push: np.ndarray, n_steps: int
    ) -> bool:
        """Hold ``forces (n_legs, 3)`` at the stance feet plus the push wrench ``(6,)``.

        Swing feet are only drawn, along ``swing``. Returns False when the physics produced a
        non-finite state (the caller ends the episode).
        """
        bad0 = bad_state_count(self.data)
        # Σ_i (p_i − c) × f_i = M₀ − c × F with M₀ = Σ_i p_i × f_i and F = Σ_i f_i fixed over
        # the period: per physics step only c × F changes (plain floats, no numpy call)
        fx, fy, fz = forces.sum(axis=0).tolist()
        m0x, m0y, m0z = (cross(self._foot_pos, forces).sum(axis=0) + push[3:]).tolist()
        xfrc = self.data.xfrc_applied[self._trunk]
        xfrc[0:3] = (fx + push[0], fy + push[1], fz + push[2])
        com = self.data.xipos[self._trunk]
        model, data, step = self.model, self.data, mujoco.mj_step
        for _ in range(n_steps):
            cx, cy, cz = com.tolist()
            xfrc[3] = m0x - (cy * fz - cz * fy)
            xfrc[4] = m0y - (cz * fx - cx * fz)
            xfrc[5] = m0z - (cx * fy - cy * fx)
            step(model, data)
        xfrc[:] = 0.0
        # MuJoCo resets the data when the state blows up; its warning counters tell
        if bad_state_count(self.data) != bad0 or not (
            np.all(np.isfinite(self.data.qpos)) and np.all(np.isfinite(self.data.qvel))
        ):
            return False
        self._show_feet(contact, swing, self.time)
        return True
