"""so3loco.envs: Gymnasium environments; importing this module registers every id.

| id                           | robot     | surface | gaits                                      |
|------------------------------|-----------|---------|--------------------------------------------|
| so3loco/MonopodSRB-v0        | monopod   | ground  | hop                                        |
| so3loco/BipedSRB-v0          | biped     | ground  | walk, run                                  |
| so3loco/TripodSRB-v0         | tripod    | ground  | wave, pronk, stand                         |
| so3loco/QuadrupedSRB-v0      | quadruped | ground  | trot, pace, bound, gallop, pronk, stand    |
| so3loco/QuintapedSRB-v0      | quintaped | ground  | wave, trot, pronk, stand                   |
| so3loco/QuadrupedWallSRB-v0  | quadruped | wall    | trot (T_st 0.25 s, T_sw 0.15 s), stand     |

The same robots articulated (three-joint legs, leg controller at 1 kHz): so3loco/Monopod-v0,
Biped-v0, Tripod-v0, Quadruped-v0, Quintaped-v0 and QuadrupedWall-v0, same gaits.

A robot of your own: :func:`register_robot` (``envs/registry.py``) records it with its gaits
and command ranges and registers ``so3loco/<Name>SRB-v0`` and ``so3loco/<Name>-v0``.

so3loco/QuadrupedBackflipSRB-v0: the back-flip maneuver (:func:`so3loco.controller.backflip`:
stand, crouch, jump, a full turn in pitch, land on four feet, stand) by Table I's body on
0.45 m legs (``quadruped_long_legs``: the flip's touch-down needs more than Table I's 0.34 m),
2.5 s episodes.

so3loco/QuadrupedBackflip-v0: the back-flip articulated (:func:`so3loco.controller.
tall_backflip`: the crouch at 0.2 m), Table I's body on 0.65 m three-joint legs
(``quadruped_flip``, its leg design ``LEG_DESIGNS["quadruped_flip"]``): in the flight the
legs tuck and turn with the trunk, then reach for the landing footholds; 2.5 s episodes.

so3loco/QuadrupedSideBackFlipSRB-v0: a side flip then a back-flip
(:func:`so3loco.controller.side_back_flip`: a full turn about the long axis, stand, a full
turn in pitch, stand), the same body and legs, 4.0 s episodes: the maneuver for which no
Euler chart is right.

so3loco/QuadrupedFloorToWallSRB-v0: Table I's quadruped walks to a wall 1 m ahead, pitches
through 90° onto it and climbs 0.5 m (:func:`so3loco.controller.floor_to_wall` on the terrain
``"floor_to_wall"``, :class:`so3loco.controller.terrain.FloorWall`), 9.7 s episodes.
"""

import os

# headless rendering: MuJoCo's EGL backend unless the user chose one or has a display
if "MUJOCO_GL" not in os.environ and not (
    os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
):
    os.environ["MUJOCO_GL"] = "egl"

from .registry import COMMAND_RANGES as DEFAULT_RANGES  # noqa: E402
from .registry import (  # noqa: E402
    RESERVED_IDS,
    RESERVED_NAMES,
    env_ids,
    register_id,
    register_robot,
    unregister_robot,
)

_LAZY = {
    "LeggedEnv": ".legged_env",
    "ACTION_MODES": ".legged_env",
    "FIDELITIES": ".legged_env",
    "register_mjcf_robot": ".fidelity.mjcf_robot",
    "robot_from_mjcf": ".fidelity.mjcf_robot",
    "TerrainCurriculum": ".task.curriculum",
    "TERRAIN_LEVELS": ".task.terrains",
    "TERRAINS": ".task.terrains",
    "make_terrain": ".task.terrains",
}
"""Names that need MuJoCo, imported on first use: registering the ids needs Gymnasium alone,
so ``import so3loco`` (and its controller) works where MuJoCo is not installed."""


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(_LAZY[name], __name__), name)
    globals()[name] = value
    return value


__all__ = [
    "LeggedEnv",
    "ACTION_MODES",
    "DEFAULT_RANGES",
    "FIDELITIES",
    "ENV_IDS",
    "env_ids",
    "register_robot",
    "register_mjcf_robot",
    "robot_from_mjcf",
    "SHIPPED_IDS",
    "unregister_robot",
    "TERRAINS",
    "TERRAIN_LEVELS",
    "TerrainCurriculum",
    "make_terrain",
]

_SPECS = {
    "so3loco/MonopodSRB-v0": dict(robot="monopod", surface="ground", fidelity="srb"),
    "so3loco/BipedSRB-v0": dict(robot="biped", surface="ground", fidelity="srb"),
    "so3loco/TripodSRB-v0": dict(robot="tripod", surface="ground", fidelity="srb"),
    "so3loco/QuadrupedSRB-v0": dict(robot="quadruped", surface="ground", fidelity="srb"),
    "so3loco/QuintapedSRB-v0": dict(robot="quintaped", surface="ground", fidelity="srb"),
    "so3loco/QuadrupedWallSRB-v0": dict(robot="quadruped", surface="wall", fidelity="srb"),
    "so3loco/Monopod-v0": dict(robot="monopod", surface="ground", fidelity="articulated"),
    "so3loco/Biped-v0": dict(robot="biped", surface="ground", fidelity="articulated"),
    "so3loco/Tripod-v0": dict(robot="tripod", surface="ground", fidelity="articulated"),
    "so3loco/Quadruped-v0": dict(robot="quadruped", surface="ground", fidelity="articulated"),
    "so3loco/Quintaped-v0": dict(robot="quintaped", surface="ground", fidelity="articulated"),
    "so3loco/QuadrupedWall-v0": dict(robot="quadruped", surface="wall", fidelity="articulated"),
    "so3loco/QuadrupedBackflipSRB-v0": dict(
        robot="quadruped_long_legs", surface="ground", fidelity="srb", maneuver="backflip"
    ),
    "so3loco/QuadrupedBackflip-v0": dict(
        robot="quadruped_flip", surface="ground", fidelity="articulated", maneuver="tall_backflip"
    ),
    "so3loco/QuadrupedSideBackFlipSRB-v0": dict(
        robot="quadruped_long_legs", surface="ground", fidelity="srb", maneuver="side_back_flip"
    ),
    "so3loco/QuadrupedFloorToWallSRB-v0": dict(
        robot="quadruped",
        surface="ground",
        fidelity="srb",
        maneuver="floor_to_wall",
        terrain="floor_to_wall",
    ),
}
ENV_IDS = tuple(_SPECS)
"""The built-in ids; :func:`env_ids` adds those of robots added with :func:`register_robot`."""

for _id, _kwargs in _SPECS.items():
    register_id(_id, _kwargs)

SHIPPED_IDS = ("so3loco/Go1-v0", "so3loco/Go1SRB-v0", "so3loco/Spot-v0", "so3loco/SpotSRB-v0")
"""Real robots from their model files (:mod:`so3loco.envs.fidelity.mjcf_robot`), read on first use:
the model file itself (``fidelity="articulated"``) and its single rigid body."""
for _robot in ("go1", "spot"):
    _stem = _robot.capitalize()
    register_id(f"so3loco/{_stem}-v0", dict(robot=_robot, surface="ground", fidelity="articulated"))
    register_id(f"so3loco/{_stem}SRB-v0", dict(robot=_robot, surface="ground", fidelity="srb"))
RESERVED_NAMES.update(("go1", "spot"))
RESERVED_IDS.update(env_ids())
