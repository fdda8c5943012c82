"""The articulated model generated from a :class:`~so3loco.controller.Robot`: its legs'
design (:class:`LegDesign`, per robot in :data:`LEG_DESIGNS`) and the builder.

The model is made with ``mujoco.MjSpec`` from the same :class:`Robot` the NMPC uses: the
trunk has the robot's mass and inertia; each hip carries an abduction joint (body x), a hip
joint (body y) and a knee (y), two links of half the leg length and a point-like foot sphere
with the robot's friction. Legs add ``leg_mass_fraction`` of the trunk's mass, so the
single-rigid-body model the NMPC uses is close to, but not exactly, the simulated robot.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from so3loco.controller import Robot, Surface

from .leg_parts import LegParts
from .scene import add_surfaces, add_terrain, add_trunk, new_spec

__all__ = ["LegDesign", "LEG_DESIGNS", "build_generated"]

JOINTS = ("abduct", "hip", "knee")
"""The generated legs' joints, from the trunk down."""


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


def build_generated(
    robot: Robot, surface: Surface, physics_dt: float, design: LegDesign, terrain
) -> tuple:
    """The generated model of ``robot`` on ``surface`` and ``terrain`` (compiled) and its
    :class:`~so3loco.envs.fidelity.leg_parts.LegParts`."""
    model = _build(robot, surface, physics_dt, design, terrain)
    return model, _generated_parts(model, robot, design)


def _generated_parts(model, robot: Robot, design: LegDesign) -> LegParts:
    """The parts :meth:`_build` names: joints and motors ``abduct_i, hip_i, knee_i``."""
    n = robot.n_legs
    names = [[f"{j}_{i}" for j in JOINTS] for i in range(n)]
    return LegParts.find(
        model,
        "trunk",
        names,
        names,
        [f"foot_{i}" for i in range(n)],
        [f"{part}_{i}" for i in range(n) for part in ("thigh", "shank")],
        design.foot_radius,
    )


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
