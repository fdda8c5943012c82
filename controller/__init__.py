"""so3loco.controller: the NMPC on SO(3) of Hong, Kim and Park (IROS 2020), pure numerics.

No MuJoCo and no Gymnasium here: robots and gaits are data, the planner turns a command into
an :class:`MPCProblem`, and a :class:`Controller` solves it: the :class:`NMPC` on SO(3) or
the Euler-angle :class:`ConvexMPC` (Di Carlo et al. 2018), by name through
:func:`make_controller`.
"""

from .dynamics import BodyState, SRBModel, Trajectory
from .mpc.base import (
    CONTROLLER_ALIASES,
    CONTROLLERS,
    DEFAULT_CONTROLLER,
    Controller,
    Solution,
    default_settings,
    make_controller,
    prepare_gait,
    register_controller,
)
from .mpc.convex_mpc import ConvexMPC, ConvexMPCConfig
from .mpc.nmpc import NMPC, NMPCConfig, NMPCSolution
from .mpc.qp import BACKENDS, FORMULATIONS
from .planner.gaits import DEFAULT_GAIT, GAITS, WALL_GAITS, Gait, gaits_for, get_gait
from .planner.maneuvers import (
    MANEUVERS,
    Maneuver,
    Phase,
    backflip,
    flips,
    floor_to_wall,
    side_back_flip,
    tall_backflip,
)
from .planner.reference import (
    FOOTHOLD_HIPS,
    Command,
    PlanSpec,
    ReferenceAnchor,
    StepReference,
    desired_rotation,
    desired_velocity,
    foothold,
    path_displacement,
    plan,
    touchdown_footholds,
)
from .problem import MPCProblem, Reference
from .robots import ROBOTS, Robot, get_robot
from .surface import GROUND, WALL, ForceLimits, Surface, contact_frames, plane_limits

__all__ = [
    "BACKENDS",
    "CONTROLLER_ALIASES",
    "CONTROLLERS",
    "DEFAULT_CONTROLLER",
    "Controller",
    "ConvexMPC",
    "ConvexMPCConfig",
    "Solution",
    "default_settings",
    "make_controller",
    "prepare_gait",
    "MANEUVERS",
    "Maneuver",
    "Phase",
    "backflip",
    "side_back_flip",
    "tall_backflip",
    "flips",
    "floor_to_wall",
    "register_controller",
    "DEFAULT_GAIT",
    "FORMULATIONS",
    "GAITS",
    "GROUND",
    "ROBOTS",
    "WALL",
    "WALL_GAITS",
    "BodyState",
    "Command",
    "ForceLimits",
    "Gait",
    "MPCProblem",
    "PlanSpec",
    "NMPC",
    "NMPCConfig",
    "NMPCSolution",
    "Reference",
    "StepReference",
    "ReferenceAnchor",
    "Robot",
    "SRBModel",
    "Surface",
    "contact_frames",
    "plane_limits",
    "Trajectory",
    "FOOTHOLD_HIPS",
    "desired_rotation",
    "desired_velocity",
    "foothold",
    "path_displacement",
    "touchdown_footholds",
    "gaits_for",
    "get_gait",
    "get_robot",
    "plan",
]
