"""The env's keyword arguments, checked and resolved before anything is built.

:func:`check_env_arguments` checks every argument of :class:`~so3loco.envs.LeggedEnv` by type
and value (:mod:`.arguments`): a bad one raises naming it and what is valid, and nothing is
built. It resolves what follows from them (the robot and surface objects, the contact
schedule: a gait or a maneuver, the command ranges, the push schedule, the randomization,
the controller's settings) into an :class:`EnvArguments`, which the env builds from.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from so3loco.controller import (
    CONTROLLER_ALIASES,
    DEFAULT_GAIT,
    GROUND,
    HIP_VELOCITIES,
    MANEUVERS,
    ROBOTS,
    WALL,
    Maneuver,
    Robot,
    Surface,
    get_gait,
    get_robot,
)
from so3loco.controller.planner import reference

from .actions import ACTION_MODES
from .arguments import check_choice, check_number, check_range, check_vector
from .env_config import defaults
from .fidelity.articulated_fidelity import ArticulatedFidelity
from .fidelity.mjcf_robot import load_shipped
from .fidelity.srb_fidelity import SRBFidelity
from .observation import check_blocks
from .registry import COMMAND_RANGES, ROBOT_MODELS, check_id_arguments
from .task.commands import RANGE_ARGUMENTS, CommandSource, speed_limits
from .task.pushes import PushSchedule
from .task.randomization import Randomization
from .task.terrains import make_terrain

__all__ = [
    "EnvArguments",
    "check_env_arguments",
    "CAMERAS",
    "FOOTHOLD_HIP",
    "FIDELITIES",
    "PLANNERS",
    "SURFACES",
    "DEFAULT_RANGES",
]

CAMERAS = ("follow", "fixed")
FOOTHOLD_HIP = HIP_VELOCITIES
FIDELITIES = {"srb": SRBFidelity, "articulated": ArticulatedFidelity}
PLANNERS = {"compiled": reference, "numpy": reference}
"""The planner by the names earlier versions gave its compiled twin and its numpy reference:
both are now the one planner, :mod:`so3loco.controller.planner.reference` (compiled kernels)."""
SURFACES = {"ground": GROUND, "wall": WALL}

DEFAULT_RANGES = COMMAND_RANGES  # per robot (vx, vy, yaw rate); see envs/registry.py


@dataclass(frozen=True)
class EnvArguments:
    """The env's arguments, checked, with what follows from them resolved.

    ``schedule`` is the contact schedule: the gait, or the maneuver when there is one (which
    then sets the command to zero and the foothold hip to ``"measured"``). ``commands``,
    ``pushes`` and ``randomization`` are built from their arguments; ``controller_config``
    is ``nmpc_config`` where that was given; ``model_file`` the robot's
    :class:`~so3loco.envs.fidelity.mjcf_robot.MJCFRobot` when it was read from one.
    """

    robot: Robot
    surface: Surface
    fidelity: str
    schedule: Any
    maneuver: Maneuver | None
    action_mode: str
    expert_labels: bool
    commands: CommandSource
    command_interval: float | None
    pushes: PushSchedule
    residual_scale: float
    joint_gains: tuple[float, float, float]
    controller: Any
    controller_config: Any
    render_mode: str | None
    physics_dt: float
    randomization: Randomization
    foothold_hip: str
    planner: str
    report_timing: bool
    frame: tuple[int, int]
    camera: str
    obs_blocks: tuple[str, ...]
    privileged_info: bool
    terrain: str
    terrain_level: int
    terrain_aware: bool
    model_file: Any = None


def check_env_arguments(
    *,
    robot,
    surface,
    fidelity,
    gait,
    action_mode,
    expert_labels,
    command,
    vx_range,
    vy_range,
    yaw_rate_range,
    push_force,
    push_interval,
    push_duration,
    push_offset,
    residual_scale,
    nmpc_config,
    controller,
    controller_config,
    render_mode,
    physics_dt,
    mass_scale,
    friction,
    motor_strength,
    leg_mass_scale,
    obs_noise,
    latency_steps,
    foothold_hip,
    planner,
    maneuver,
    report_timing,
    width,
    height,
    camera,
    obs_blocks,
    privileged_info,
    command_interval,
    terrain,
    terrain_level,
    terrain_aware,
    joint_kp,
    joint_kd,
    joint_scale,
    env_id,
    render_modes,
) -> EnvArguments:
    """:class:`EnvArguments` from :class:`~so3loco.envs.LeggedEnv`'s keyword arguments (its
    docstring describes each), those of a plain kind already checked
    (:func:`~so3loco.envs.env_config.check_declared`): here the ones that need others to be
    checked; ``render_modes``: the env's ``metadata["render_modes"]``."""
    check_id_arguments(dict(robot=robot, surface=surface, fidelity=fidelity,
                            maneuver=maneuver, terrain=terrain, env_id=env_id))  # fmt: skip
    if isinstance(robot, Robot):  # a robot object: registered, then used by name
        if ROBOTS.get(robot.name) is not robot:
            raise ValueError(
                f"robot {robot.name!r} is not registered: call "
                f"so3loco.envs.register_robot(robot, gaits, command_ranges) first"
            )
        robot = robot.name
    if not isinstance(robot, str):
        raise TypeError(f"robot must be a robot's name or a Robot, got {robot!r}")
    load_shipped(robot)  # a real robot's model file, read on first use
    robot_obj = get_robot(robot)
    if ACTION_MODES[action_mode].joints and fidelity != "articulated":
        raise ValueError(
            f"action_mode {action_mode!r} acts on joints: it needs an articulated id "
            f"(fidelity='articulated'), got fidelity={fidelity!r}"
        )
    joint_gains = (joint_kp, joint_kd, joint_scale)
    _check_joint_gains_need_joints(joint_gains, fidelity)
    if render_mode is not None:
        check_choice("render_mode", render_mode, render_modes)
    if gait is not None and not isinstance(gait, str):
        raise TypeError(f"gait must be a gait's name or None, got {gait!r}")
    if gait == "":
        raise ValueError("gait '' names no gait: give a gait's name, or None for the default")
    frame = (width, height)
    if command is not None:
        command = check_vector("command", command, 3, "(vx, vy, yaw_rate)")
    vx_range, vy_range, yaw_rate_range = (
        None if value is None else check_range(name, value)
        for name, value in (
            ("vx_range", vx_range),
            ("vy_range", vy_range),
            ("yaw_rate_range", yaw_rate_range),
        )
    )
    obs_blocks = check_blocks(obs_blocks, fidelity)
    if command_interval is not None:
        command_interval = check_number(
            "command_interval", command_interval, minimum=0.0, exclusive_minimum=True
        )
        if command is not None or maneuver is not None:
            raise ValueError(
                "command_interval resamples a sampled command: it needs command=None and "
                "no maneuver"
            )
    surface_obj = SURFACES[surface]
    # a surface the feet must pull on takes the climbing gaits and command ranges
    wall = surface_obj.f_pull > 0.0
    maneuver = _resolve_maneuver(maneuver, robot_obj.n_legs)
    if maneuver is not None:
        if gait is not None or command is not None:
            raise ValueError("a maneuver sets the contacts and the motion: give no gait or command")
        _check_maneuver_fits(maneuver, robot_obj, surface_obj, terrain, terrain_level)
        # the maneuver is the contact schedule; feet land where the flight carries the hips
        schedule = maneuver
        command = (0.0, 0.0, 0.0)
        foothold_hip = "measured"
    else:
        schedule = get_gait(robot, gait or DEFAULT_GAIT[robot], wall=wall)
        if foothold_hip is None:
            foothold_hip = FIDELITIES[fidelity].default_foothold_hip(robot)
    range_key = f"{robot}_wall" if wall else robot
    # a maneuver commands nothing: a robot variant made for one needs no ranges
    no_ranges = ((0.0, 0.0),) * 3
    d_vx, d_vy, d_yaw = (
        DEFAULT_RANGES.get(range_key, no_ranges) if maneuver else (DEFAULT_RANGES[range_key])
    )
    ranges = tuple(
        default if given is None else given
        for default, given in zip(
            (d_vx, d_vy, d_yaw), (vx_range, vy_range, yaw_rate_range), strict=True
        )
    )
    if maneuver is None:
        limits = speed_limits(robot_obj, schedule)
        for name, given, limit, unit in zip(
            RANGE_ARGUMENTS, (vx_range, vy_range, yaw_rate_range), limits,
            ("m/s", "m/s", "rad/s"), strict=True,
        ):  # fmt: skip
            if given is not None and max(abs(given[0]), abs(given[1])) > limit:
                raise ValueError(
                    f"{name}={tuple(given)!r} reaches beyond what the {robot}'s gait "
                    f"{schedule.name!r} can step: at most {limit:.3g} {unit} (a stance foot "
                    f"stays within the leg's span 2 ℓ while the body moves, "
                    f"envs/task/commands.py)"
                )
    owner = (
        "the given"
        if any(r is not None for r in (vx_range, vy_range, yaw_rate_range))
        else f"the {robot}'s"
    )
    # a standing gait keeps its feet where they are: the body can only hold still
    commands = CommandSource(schedule.name, schedule.t_swing <= 0.0, command, ranges, owner=owner)
    pushes = PushSchedule(push_force, push_interval, push_duration, push_offset)

    randomization = Randomization(
        mass_scale, friction, motor_strength, leg_mass_scale, obs_noise, latency_steps
    )
    randomization.check_fidelity(fidelity)
    if nmpc_config is not None:
        named = (
            CONTROLLER_ALIASES.get(controller, controller) if isinstance(controller, str) else None
        )
        if named != "nmpc" or controller_config is not None:
            raise ValueError(
                "nmpc_config sets the NMPC's settings; with another controller or with "
                "controller_config, pass the settings as controller_config alone"
            )
        controller_config = nmpc_config
    return EnvArguments(
        robot=robot_obj,
        surface=surface_obj,
        fidelity=fidelity,
        schedule=schedule,
        maneuver=maneuver,
        action_mode=action_mode,
        expert_labels=expert_labels,
        commands=commands,
        command_interval=command_interval,
        pushes=pushes,
        residual_scale=residual_scale,
        joint_gains=joint_gains,
        controller=controller,
        controller_config=controller_config,
        render_mode=render_mode,
        physics_dt=physics_dt,
        randomization=randomization,
        foothold_hip=foothold_hip,
        planner=planner,
        report_timing=report_timing,
        frame=frame,
        camera=camera,
        obs_blocks=obs_blocks,
        privileged_info=privileged_info,
        terrain=terrain,
        terrain_level=terrain_level,
        terrain_aware=terrain_aware,
        model_file=ROBOT_MODELS.get(robot),
    )


def _check_maneuver_fits(maneuver: Maneuver, robot: Robot, surface: Surface, terrain: str,
                         level: int) -> None:  # fmt: skip
    """``ValueError`` unless the maneuver can be done here: on enough feet
    (``Maneuver.min_legs``), from a floor (a surface the feet need not pull on), and, for one
    that turns onto another face (``surface_turns``), over a terrain that has one."""
    if robot.n_legs < maneuver.min_legs:
        raise ValueError(
            f"maneuver {maneuver.name!r} needs at least {maneuver.min_legs} feet; robot "
            f"{robot.name!r} has {robot.n_legs}"
        )
    if surface.f_pull > 0.0:
        raise ValueError(
            f"maneuver {maneuver.name!r} starts from a floor; the surface {surface.name!r} "
            f"holds the feet by adhesion"
        )
    if maneuver.surface_turns:
        world = make_terrain(terrain, level, np.random.default_rng(0), surface)
        if not len(world.planes):
            raise ValueError(
                f"maneuver {maneuver.name!r} turns onto another face: it needs a terrain with "
                f"one (terrain='floor_to_wall'), got terrain={terrain!r}"
            )


def _resolve_maneuver(maneuver, n_legs: int) -> Maneuver | None:
    """A maneuver from a name of ``MANEUVERS`` or a :class:`Maneuver`; None stays None."""
    if maneuver is None:
        return None
    if isinstance(maneuver, str):
        if maneuver not in MANEUVERS:
            raise ValueError(f"unknown maneuver {maneuver!r}; valid maneuvers: {sorted(MANEUVERS)}")
        maneuver = MANEUVERS[maneuver](n_legs=n_legs)
    if not isinstance(maneuver, Maneuver):
        raise TypeError(f"maneuver must be a name or a Maneuver, got {type(maneuver).__name__}")
    if maneuver.n_legs != n_legs:
        raise ValueError(
            f"maneuver {maneuver.name!r} has {maneuver.n_legs} legs, the robot {n_legs}"
        )
    return maneuver


_JOINT_GAINS = ("joint_kp", "joint_kd", "joint_scale")


def _check_joint_gains_need_joints(gains, fidelity: str) -> None:
    """``ValueError`` when joint gains other than the defaults are given to a fidelity without
    joints (an SRB id's ``joint_kp`` was taken and ignored)."""
    if fidelity == "articulated":
        return
    default = defaults()
    given = [n for n, v in zip(_JOINT_GAINS, gains, strict=True) if v != default[n]]
    if given:
        raise ValueError(
            f"{given} set the joint PD of the articulated legs, which the {fidelity!r} fidelity "
            "does not simulate; use an articulated id (e.g. so3loco/Quadruped-v0)"
        )
