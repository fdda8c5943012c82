"""The ids, and adding a robot with one call.

A robot is data (:class:`~so3loco.controller.robots.Robot`); what an environment needs beside
it is its gaits, its default gait and its command ranges. :func:`register_robot` records all
four where the planner and the environments look them up, checks them against each other,
and registers the robot's Gymnasium ids, so the CLI and ``gym.make`` take them like the
built-in ones:

    from so3loco.controller import Gait, Robot
    from so3loco.envs import register_robot

    hexapod = Robot(name="hexapod", mass=30.0, inertia=(0.3, 0.8, 1.0), hips=..., ...)
    register_robot(
        hexapod,
        gaits=[Gait("tripod", 0.15, 0.15, (0.0, 0.5, 0.0, 0.5, 0.0, 0.5))],
        command_ranges=((0.0, 0.6), (-0.2, 0.2), (-0.4, 0.4)),
    )
    env = gym.make("so3loco/HexapodSRB-v0")   # and so3loco/Hexapod-v0, articulated

:func:`env_ids` lists every registered so3loco id, the built-in and the added ones.
"""

from __future__ import annotations

from collections.abc import Sequence

from gymnasium.envs.registration import register, registry

from so3loco.controller import (
    DEFAULT_CONTROLLER,
    DEFAULT_GAIT,
    GAITS,
    MANEUVERS,
    ROBOTS,
    Gait,
    Robot,
    default_settings,
)

from .arguments import check_range

__all__ = [
    "register_robot",
    "unregister_robot",
    "env_ids",
    "register_id",
    "EPISODE_STEPS",
    "COMMAND_RANGES",
]

BUILT_IN_ROBOTS = frozenset(ROBOTS)
"""The robots that ship with the package: :func:`unregister_robot` refuses them."""

# episodes: 10 s for the paper's SRB experiments, 20 s for the articulated robots; a
# maneuver's lasts its episode_time (2.5 s for the back-flip: it ends standing)
EPISODE_STEPS = {"srb": 400, "articulated": 800}
CONTROL_PERIOD = default_settings(DEFAULT_CONTROLLER).dt
"""The env step (s): one control period of the default controller's settings (25 ms); a
maneuver's episode_time and the commands' seconds are counted in it."""

# Documented command ranges per robot: (vx, vy, yaw rate). Wall: vx is the climbing speed.
COMMAND_RANGES: dict[str, tuple[tuple[float, float], ...]] = {
    "monopod": ((0.0, 0.5), (-0.1, 0.1), (0.0, 0.0)),
    "biped": ((0.0, 0.6), (-0.1, 0.1), (-0.2, 0.2)),
    "tripod": ((0.0, 0.5), (-0.2, 0.2), (-0.3, 0.3)),
    "quadruped": ((0.0, 1.5), (-0.3, 0.3), (-0.5, 0.5)),
    "quintaped": ((0.0, 0.6), (-0.2, 0.2), (-0.3, 0.3)),
    "quadruped_wall": ((0.0, 0.4), (-0.1, 0.1), (0.0, 0.0)),
}


ROBOT_MODELS: dict = {}
"""The robots read from model files, by name: what :func:`~so3loco.envs.fidelity.mjcf_robot.
mjcf_report` read (an :class:`~so3loco.envs.fidelity.mjcf_robot.MJCFRobot`; the articulated fidelity
builds its model from the file named there)."""


RESERVED_NAMES: set[str] = set(BUILT_IN_ROBOTS) | set(COMMAND_RANGES)
"""Robot names a user's robot may not take: the built-in robots', the names of the shipped
tables (``quadruped_wall``: the wall ids' command ranges) and the shipped model files'
(``go1``, ``spot``; added by :mod:`so3loco.envs`)."""
RESERVED_IDS: set[str] = set()
"""The ids so3loco registers itself (filled by :mod:`so3loco.envs`): no user robot takes one."""


def ids_of(name: str) -> tuple[str, str]:
    """The ids of a robot named ``name``: ``(so3loco/<Name>SRB-v0, so3loco/<Name>-v0)``."""
    stem = _id_stem(name)
    return f"so3loco/{stem}SRB-v0", f"so3loco/{stem}-v0"


def claim_name(name, replace: bool = False) -> tuple[str, str]:
    """Check that a user's robot may be registered as ``name``: a lower-case identifier, none
    of :data:`RESERVED_NAMES`, its ids none of :data:`RESERVED_IDS` nor another robot's, and
    not registered already unless ``replace``. Changes nothing; returns its ids, or
    ``ValueError`` naming the clash."""
    if not isinstance(name, str) or not name.isidentifier() or not name.islower():
        raise ValueError(f"a robot's name must be a lower-case identifier, got {name!r}")
    if name in RESERVED_NAMES:
        raise ValueError(f"{name!r} is the name of a robot that ships with so3loco; choose another")
    ids = ids_of(name)
    for env_id in ids:
        spec = registry.get(env_id)
        other = None if spec is None else spec.kwargs.get("robot")
        if env_id in RESERVED_IDS:
            raise ValueError(f"{name!r} would take {env_id!r}, a shipped id; choose another name")
        if spec is not None and other != name:
            raise ValueError(
                f"{name!r} would take {env_id!r}, the id of the robot {other!r}; choose another"
                " name"
            )
    if name in ROBOTS and not replace:
        raise ValueError(
            f"a robot named {name!r} is registered already; pass replace=True to replace it"
        )
    return ids


def register_id(
    env_id: str, kwargs: dict, entry_point: str = "so3loco.envs.legged_env:LeggedEnv"
) -> None:
    """Register one so3loco id with Gymnasium (the episode length from its fidelity);
    ``gym.make_vec`` makes it a :class:`~so3loco.envs.vectorized.vector.LeggedVectorEnv`.
    An id registered already with the same arguments is left as it is; with others it is
    refused (``ValueError``)."""
    if env_id in registry:
        own = {k: v for k, v in registry[env_id].kwargs.items() if k != "env_id"}
        if own != kwargs:
            raise ValueError(f"{env_id!r} is registered already, as {own}")
        return
    if "maneuver" in kwargs:
        maneuver = MANEUVERS[kwargs["maneuver"]]()
        steps = int(round(maneuver.episode_time / CONTROL_PERIOD))
    else:
        steps = EPISODE_STEPS[kwargs["fidelity"]]
    register(
        id=env_id,
        entry_point=entry_point,
        vector_entry_point="so3loco.envs.vectorized.vector:LeggedVectorEnv",
        kwargs=dict(kwargs, env_id=env_id),
        max_episode_steps=steps,
    )


def check_id_arguments(values: dict) -> None:
    """``ValueError`` when ``values`` (an env's arguments) override what their id
    (``values["env_id"]``) fixes: its robot, surface, fidelity, maneuver or terrain; the
    message names the id that has them, if one is registered."""
    env_id = values.get("env_id")
    if env_id is None:
        return
    spec = registry.get(env_id)
    if spec is None:
        raise ValueError(f"env_id {env_id!r} is not a registered id")
    own = {k: v for k, v in spec.kwargs.items() if k != "env_id"}

    def name_of(value):
        return getattr(value, "name", value)

    changed = {k: values[k] for k, v in own.items() if name_of(values.get(k)) != v}
    maneuver = values.get("maneuver")
    known = not isinstance(maneuver, str) or maneuver in MANEUVERS  # else: "valid maneuvers"
    if "maneuver" not in own and maneuver is not None and known:  # a gait's id
        changed["maneuver"] = maneuver
    if not changed:
        return
    wanted = {**own, **{k: name_of(v) for k, v in changed.items()}}
    others = [
        i
        for i, s in registry.items()
        if i.startswith("so3loco/")
        and {k: v for k, v in s.kwargs.items() if k != "env_id"} == wanted
    ]
    use = f"use {others[0]!r}" if others else "make it with so3loco.envs.LeggedEnv(**arguments)"
    given = ", ".join(f"{k}={v!r}" for k, v in changed.items())
    raise ValueError(f"{env_id!r} is {own}; {given} would build another env under its name: {use}")


def env_ids() -> tuple[str, ...]:
    """Every so3loco id registered with Gymnasium, in registration order."""
    return tuple(i for i in registry if i.startswith("so3loco/"))


def _id_stem(name: str) -> str:
    return "".join(part.capitalize() for part in name.split("_"))


def register_robot(
    robot: Robot,
    gaits: Sequence[Gait],
    command_ranges: tuple[tuple[float, float], ...],
    default_gait: str | None = None,
    ids: bool = True,
    replace: bool = False,
) -> tuple[str, ...]:
    """Make ``robot`` available to the planner, the environments and the CLI.

    Args:
        robot: the robot (its ``name`` becomes its key; a built-in name is refused).
        gaits: its gaits, each with one phase offset per leg.
        command_ranges: ``((vx_min, vx_max), (vy_min, vy_max), (yaw_min, yaw_max))``, what a
            sampled command ranges over.
        default_gait: the gait an env uses unless told (the first of ``gaits`` when None).
        ids: also register ``so3loco/<Name>SRB-v0`` and ``so3loco/<Name>-v0`` (ground).
        replace: replace a robot of this name registered before (a notebook run again);
            without it a second registration of the name is refused.

    A name maps to its ids one to one: a shipped robot's name or id, or an id another robot
    has (``heavy`` and ``heavy_`` make the same ids), is refused naming the other
    (:func:`claim_name`). Returns the ids registered. Nothing is recorded if any argument is
    invalid.
    """
    if not isinstance(robot, Robot):
        raise TypeError(f"robot must be a Robot, got {type(robot).__name__}")
    check_robot_arguments(robot, gaits, command_ranges, default_gait)
    claim_name(robot.name, replace)
    return record_robot(robot, gaits, command_ranges, default_gait, ids)


def check_robot_arguments(robot, gaits, command_ranges, default_gait) -> None:
    """``TypeError``/``ValueError`` for gaits, ranges or a default gait that do not fit."""
    gaits = list(gaits)
    if not gaits or not all(isinstance(g, Gait) for g in gaits):
        raise TypeError("gaits must be a non-empty sequence of Gait")
    for g in gaits:
        if g.n_legs != robot.n_legs:
            raise ValueError(
                f"gait {g.name!r} has {g.n_legs} phase offsets, the robot {robot.n_legs} legs"
            )
    table = {g.name: g for g in gaits}
    default_gait = gaits[0].name if default_gait is None else default_gait
    if default_gait not in table:
        raise ValueError(f"default_gait {default_gait!r} is none of {sorted(table)}")
    if not isinstance(command_ranges, (tuple, list)) or len(command_ranges) != 3:
        raise ValueError(
            f"command_ranges must be three (min, max) pairs (vx, vy, yaw rate), got "
            f"{command_ranges!r}"
        )
    for name, r in zip(("vx range", "vy range", "yaw rate range"), command_ranges, strict=True):
        check_range(name, r)


def record_robot(robot, gaits, command_ranges, default_gait, ids: bool) -> tuple[str, ...]:
    """Record a checked robot in the tables (and its ids when ``ids``), forgetting one of its
    name recorded before (``replace``); returns the ids."""
    if robot.name in ROBOTS and robot.name not in RESERVED_NAMES:
        unregister_robot(robot.name)
    gaits = list(gaits)
    table = {g.name: g for g in gaits}
    default_gait = gaits[0].name if default_gait is None else default_gait
    ranges = tuple(
        check_range(name, r)
        for name, r in zip(("vx range", "vy range", "yaw rate range"), command_ranges, strict=True)
    )
    ROBOTS[robot.name] = robot
    GAITS[robot.name] = table
    DEFAULT_GAIT[robot.name] = default_gait
    COMMAND_RANGES[robot.name] = ranges
    if not ids:
        return ()
    srb, articulated = ids_of(robot.name)
    made = {
        srb: dict(robot=robot.name, surface="ground", fidelity="srb"),
        articulated: dict(robot=robot.name, surface="ground", fidelity="articulated"),
    }
    for env_id, kwargs in made.items():
        register_id(env_id, kwargs)
    return tuple(made)


def unregister_robot(name: str) -> None:
    """Undo :func:`register_robot`: forget the robot, its gaits, ranges and ids."""
    if name in RESERVED_NAMES:
        raise ValueError(f"{name!r} ships with so3loco and cannot be unregistered")
    if name not in ROBOTS:
        raise ValueError(f"no registered robot {name!r}")
    for table in (ROBOTS, GAITS, DEFAULT_GAIT, COMMAND_RANGES, ROBOT_MODELS):
        table.pop(name, None)
    for env_id in [i for i, spec in registry.items() if spec.kwargs.get("robot") == name]:
        del registry[env_id]
