"""so3loco.controller: the NMPC on SO(3) of Hong, Kim and Park (IROS 2020), pure numerics.

No MuJoCo and no Gymnasium here: robots and gaits are data, the planner turns a command into
an :class:`MPCProblem`, and :class:`NMPC` solves it.
"""

from .dynamics import BodyState, SRBModel, Trajectory
from .gaits import DEFAULT_GAIT, GAITS, WALL_GAITS, Gait, gaits_for, get_gait
from .nmpc import NMPC, NMPCConfig, NMPCSolution
from .qp import BACKENDS, FORMULATIONS
from .reference import Command, MPCProblem, ReferenceAnchor, foothold, plan
from .robots import ROBOTS, Robot, get_robot
from .surface import GROUND, WALL, ForceLimits, Surface

__all__ = [
    "BACKENDS",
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
    "NMPC",
    "NMPCConfig",
    "NMPCSolution",
    "ReferenceAnchor",
    "Robot",
    "SRBModel",
    "Surface",
    "Trajectory",
    "foothold",
    "gaits_for",
    "get_gait",
    "get_robot",
    "plan",
]
