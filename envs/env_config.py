"""Every argument of :class:`~so3loco.envs.LeggedEnv`, declared once: :class:`EnvConfig`.

Each field of :class:`EnvConfig` is an env argument: its type, its default and, in the
field's metadata, the kind of value it takes (a check of :mod:`so3loco.envs.arguments`, with
its bounds or choices) and a one-line doc. From them follow the env's signature, the
``Arguments`` table of its docstring (:func:`arguments_table`), the checks (each field's
kind, then the methods that check an argument against others) and the command line's env
flags (:func:`add_flag`). :data:`ARGUMENTS` is the fields' declarations as a tuple.

A config that was made is valid: ``EnvConfig(**kwargs)`` raises ``TypeError`` or
``ValueError`` naming the first bad argument and what is valid, before anything is built.
What follows from the arguments (the robot and surface objects, the contact schedule, the
command ranges, the push schedule, the randomization) the env asks of it.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from so3loco.controller import (
    DEFAULT_CONTROLLER,
    DEFAULT_GAIT,
    FOOTHOLD_HIPS,
    GROUND,
    MANEUVERS,
    ROBOTS,
    WALL,
    Maneuver,
    Robot,
    Surface,
    get_gait,
    get_robot,
)

from .actions import ACTION_MODES
from .arguments import (
    check_bool,
    check_choice,
    check_int,
    check_number,
    check_range,
    check_vector,
)
from .fidelity.articulated_fidelity import ArticulatedFidelity
from .fidelity.base import Fidelity
from .fidelity.mjcf_robot import load_shipped
from .fidelity.srb_fidelity import SRBFidelity
from .observation import check_blocks
from .registry import COMMAND_RANGES, ROBOT_MODELS, check_id_arguments
from .task.commands import RANGE_ARGUMENTS, CommandSource, speed_limits
from .task.pushes import PushSchedule
from .task.randomization import Randomization
from .task.terrains import TERRAINS, make_terrain

__all__ = [
    "Argument",
    "ARGUMENTS",
    "EnvConfig",
    "FIDELITIES",
    "SURFACES",
    "RENDER_MODES",
    "arguments_table",
    "add_flag",
]

FIDELITIES: dict[str, type[Fidelity]] = {"srb": SRBFidelity, "articulated": ArticulatedFidelity}
"""The simulations by name (each a :class:`~so3loco.envs.fidelity.base.Fidelity`): one rigid
body (the paper's) or the articulated legs."""
SURFACES = {"ground": GROUND, "wall": WALL}
"""The surfaces by name."""
RENDER_MODES = ("rgb_array",)
"""The env's render modes (its ``metadata["render_modes"]``)."""


@dataclass(frozen=True)
class Argument:
    """One env argument.

    ``kind``: ``"bool"``, ``"number"`` (with ``minimum``, ``maximum``, ``exclusive``),
    ``"int"`` (with ``minimum``, ``maximum``), ``"choice"`` (one of ``choices``, names or a
    table keyed by them), or ``"other"`` (checked with the arguments it depends on).
    """

    name: str
    default: Any
    doc: str
    kind: str = "other"
    minimum: float | None = None
    maximum: float | None = None
    exclusive: bool = False
    choices: Any = None

    def valid(self) -> tuple:
        """The valid choices of a ``"choice"`` argument."""
        return tuple(self.choices)

    def check(self, value):
        """The value in its canonical type, or ``TypeError``/``ValueError`` naming it."""
        if self.kind == "bool":
            return check_bool(self.name, value)
        if self.kind == "number":
            return check_number(self.name, value, self.minimum, self.maximum, self.exclusive)
        if self.kind == "int":
            return check_int(self.name, value, self.minimum, self.maximum)
        if self.kind == "choice":
            if value is None and self.default is None:  # an optional choice: None is "unset"
                return None
            return check_choice(self.name, value, self.valid())
        return value


def _arg(default, doc: str, kind: str = "other", **bounds) -> Any:
    """A field of :class:`EnvConfig`: its default, and its doc and kind in the metadata."""
    return field(default=default, metadata={"doc": doc, "kind": kind, **bounds})


@dataclass(frozen=True)
class EnvConfig:
    """The env's arguments, each checked when the config is made (the manual's ``Arguments``
    table is these fields). Arguments of a declared kind are checked by their declaration;
    the rest, and those valid only with others, by the ``_check_*`` methods, in the order
    the fields are declared. Canonical values are kept: the robot by its name, a maneuver as
    a :class:`~so3loco.controller.Maneuver`, the foothold hip resolved from None.
    """

    robot: str | Robot = _arg(
        "quadruped", "a robot's name or a registered ``Robot`` (``register_robot``)"
    )
    surface: str = _arg("ground", "the surface", "choice", choices=SURFACES)
    fidelity: str = _arg(
        "srb",
        '"srb" (one rigid body, the paper\'s) or "articulated" (legs, leg controller)',
        "choice",
        choices=FIDELITIES,
    )
    gait: str | None = _arg(
        None, "a gait of the robot (``so3loco.controller.planner.gaits``); None: its default"
    )
    action_mode: str = _arg(
        "residual",
        "what the action is (Action space above); the "
        "default's zero action is the expert (the NMPC's forces)",
        "choice",
        choices=ACTION_MODES,
    )
    expert_labels: bool = _arg(
        False, 'the controller\'s action in ``info["expert_action"]``', "bool"
    )
    command: tuple | None = _arg(None, "a fixed (v_x, v_y, yaw rate); None samples one per episode")
    vx_range: tuple | None = _arg(None, "(min, max) v_x of sampled commands; None: the robot's")
    vy_range: tuple | None = _arg(None, "(min, max) v_y of sampled commands; None: the robot's")
    yaw_rate_range: tuple | None = _arg(
        None, "(min, max) yaw rate of sampled commands; None: the robot's"
    )
    push_force: tuple | None = _arg(None, "(min, max) N of random 3-D pushes; None: no pushes")
    push_interval: float = _arg(1.0, "s between push onsets")
    push_duration: float = _arg(0.5, "s a push lasts")
    push_offset: float = _arg(0.0, "m from the COM where a push acts (> 0: it carries torque)")
    residual_scale: float = _arg(
        0.2, "residual scale, a fraction of f_max (of τ_max for joints)", "number", minimum=0.0
    )
    controller: Any = _arg(
        DEFAULT_CONTROLLER, "a name of ``so3loco.controller.CONTROLLERS`` or a controller object"
    )
    controller_config: Any = _arg(
        None, "the controller's settings; None: its defaults with the surface's Q̃_p"
    )
    render_mode: str | None = _arg(None, '"rgb_array" or None')
    physics_dt: float = _arg(
        1e-3,
        "MuJoCo step (s); must split the 25 ms period evenly",
        "number",
        minimum=0.0,
        exclusive=True,
    )
    mass_scale: tuple | None = _arg(None, "domain randomization: payload, (min, max) × the mass")
    friction: tuple | None = _arg(
        None, "domain randomization: (min, max) ground friction (articulated)"
    )
    motor_strength: tuple | None = _arg(
        None, "domain randomization: (min, max) × the torque limits (articulated)"
    )
    leg_mass_scale: tuple | None = _arg(
        None, "domain randomization: (min, max) × the legs' mass (articulated)"
    )
    obs_noise: float = _arg(0.0, "domain randomization: Gaussian observation noise (std)")
    latency_steps: int = _arg(0, "domain randomization: physics steps before new forces act")
    foothold_hip: str | None = _arg(
        None,
        "the hip at touch-down in (13), moving at the "
        '"commanded" or the "measured" velocity; None: '
        '"commanded" (the paper\'s), but "measured" on the '
        "articulated monopod and biped "
        "(``LegDesign.foothold_hip``)",
        "choice",
        choices=FOOTHOLD_HIPS,
    )
    maneuver: str | Maneuver | None = _arg(
        None,
        'a name of ``MANEUVERS`` ("backflip", '
        '"tall_backflip", "side_back_flip", '
        '"floor_to_wall") or a ``Maneuver``: it replaces '
        "gait and command",
    )
    report_timing: bool = _arg(False, 'wall-clock solve times in ``info["mpc"]``', "bool")
    width: int = _arg(640, "rendered frame width (pixels)", "int", minimum=16, maximum=1920)
    height: int = _arg(480, "rendered frame height (pixels)", "int", minimum=16, maximum=1080)
    camera: str = _arg(
        "follow",
        '"follow" (tracks the trunk) or "fixed" (looks at the start)',
        "choice",
        choices=("follow", "fixed"),
    )
    obs_blocks: tuple = _arg(
        (), 'optional observation blocks: "joints", "last_action", "height_scan"'
    )
    privileged_info: bool = _arg(
        False, 'the simulation\'s hidden values in ``info["privileged"]``', "bool"
    )
    command_interval: float | None = _arg(
        None, "resample the command every this many seconds (command=None)"
    )
    terrain: str = _arg(
        "flat",
        "the ground's relief, a name of ``TERRAINS``, drawn at every reset",
        "choice",
        choices=TERRAINS,
    )
    terrain_level: int = _arg(
        0, "difficulty 0 … 9 (settable for a curriculum)", "int", minimum=0, maximum=9
    )
    terrain_aware: bool = _arg(
        True, "the planner sees the terrain; False: it plans for the plane", "bool"
    )
    joint_kp: float = _arg(60.0, '"joint_pd" stiffness (N m/rad)', "number", minimum=0.0)
    joint_kd: float = _arg(2.0, '"joint_pd" damping (N m s/rad)', "number", minimum=0.0)
    joint_scale: float = _arg(
        0.5, '"joint_pd" target range around the standing pose (rad)', "number", minimum=0.0
    )
    env_id: str | None = _arg(
        None,
        "the id these arguments were registered under (the "
        "registry sets it): an id's robot, surface, fidelity, maneuver "
        "and terrain are its own, not overridable",
    )

    @classmethod
    def from_kwargs(cls, kwargs: dict[str, Any]) -> EnvConfig:
        """The config of ``LeggedEnv(**kwargs)``; ``TypeError`` naming an unknown argument and
        the valid ones."""
        unknown = sorted(set(kwargs) - set(_BY_NAME))
        if unknown:
            raise TypeError(
                f"LeggedEnv got unexpected keyword arguments {unknown}; valid: {sorted(_BY_NAME)}"
            )
        return cls(**kwargs)

    def __post_init__(self) -> None:
        for a in ARGUMENTS:
            self._set(a.name, a.check(getattr(self, a.name)))
        check_id_arguments(
            dict(
                robot=self.robot,
                surface=self.surface,
                fidelity=self.fidelity,
                maneuver=self.maneuver,
                terrain=self.terrain,
                env_id=self.env_id,
            )
        )
        self._check_robot()
        self._check_action_mode()
        self._check_joint_gains()
        if self.render_mode is not None:
            check_choice("render_mode", self.render_mode, RENDER_MODES)
        self._check_gait()
        self._check_commands()
        self._set("obs_blocks", check_blocks(self.obs_blocks, self.fidelity))
        self._check_command_interval()
        self._check_maneuver()
        self._check_ranges()
        self.commands()  # each of these checks its arguments as it is made
        self.pushes()
        self.randomization().check_fidelity(self.fidelity)

    def _set(self, name: str, value) -> None:
        object.__setattr__(self, name, value)  # a canonical value, while the config is made

    # -- the checks of arguments that need others -------------------------------------------
    def _check_robot(self) -> None:
        robot = self.robot
        if isinstance(robot, Robot):  # a robot object: registered, then used by name
            if ROBOTS.get(robot.name) is not robot:
                raise ValueError(
                    f"robot {robot.name!r} is not registered: call "
                    f"so3loco.envs.register_robot(robot, gaits, command_ranges) first"
                )
            self._set("robot", robot.name)
        if not isinstance(self.robot, str):
            raise TypeError(f"robot must be a robot's name or a Robot, got {robot!r}")
        load_shipped(self.robot)  # a real robot's model file, read on first use
        get_robot(self.robot)

    def _check_action_mode(self) -> None:
        if ACTION_MODES[self.action_mode].joints and self.fidelity != "articulated":
            raise ValueError(
                f"action_mode {self.action_mode!r} acts on joints: it needs an articulated id "
                f"(fidelity='articulated'), got fidelity={self.fidelity!r}"
            )

    def _check_joint_gains(self) -> None:
        """Joint gains other than the defaults need a fidelity with joints (an SRB id's
        ``joint_kp`` was taken and ignored)."""
        if self.fidelity == "articulated":
            return
        given = [n for n in _JOINT_GAINS if getattr(self, n) != _BY_NAME[n].default]
        if given:
            raise ValueError(
                f"{given} set the joint PD of the articulated legs, which the "
                f"{self.fidelity!r} fidelity does not simulate; use an articulated id (e.g. "
                f"so3loco/Quadruped-v0)"
            )

    def _check_gait(self) -> None:
        if self.gait is not None and not isinstance(self.gait, str):
            raise TypeError(f"gait must be a gait's name or None, got {self.gait!r}")
        if self.gait == "":
            raise ValueError("gait '' names no gait: give a gait's name, or None for the default")

    def _check_commands(self) -> None:
        if self.command is not None:
            self._set("command", check_vector("command", self.command, 3, "(vx, vy, yaw_rate)"))
        for name in RANGE_ARGUMENTS:
            value = getattr(self, name)
            if value is not None:
                self._set(name, check_range(name, value))

    def _check_command_interval(self) -> None:
        if self.command_interval is None:
            return
        self._set(
            "command_interval",
            check_number(
                "command_interval", self.command_interval, minimum=0.0, exclusive_minimum=True
            ),
        )
        if self.command is not None or self.maneuver is not None:
            raise ValueError(
                "command_interval resamples a sampled command: it needs command=None and no "
                "maneuver"
            )

    def _check_maneuver(self) -> None:
        """A maneuver from its name, on enough feet, from a floor, over a terrain with the
        face it turns onto; it replaces the gait and the command, and its feet land where
        the flight carries the hips."""
        maneuver = _resolve_maneuver(self.maneuver, self.robot_spec.n_legs)
        self._set("maneuver", maneuver)
        if maneuver is None:
            if self.foothold_hip is None:
                self._set(
                    "foothold_hip", FIDELITIES[self.fidelity].default_foothold_hip(self.robot)
                )
            return
        if self.gait is not None or self.command is not None:
            raise ValueError("a maneuver sets the contacts and the motion: give no gait or command")
        _check_maneuver_fits(
            maneuver, self.robot_spec, self.surface_spec, self.terrain, self.terrain_level
        )
        self._set("foothold_hip", "measured")

    def _check_ranges(self) -> None:
        """A given command range within what the gait can step."""
        if self.maneuver is not None:
            return
        limits = speed_limits(self.robot_spec, self.schedule)
        for name, limit, unit in zip(RANGE_ARGUMENTS, limits, ("m/s", "m/s", "rad/s"), strict=True):
            given = getattr(self, name)
            if given is not None and max(abs(given[0]), abs(given[1])) > limit:
                raise ValueError(
                    f"{name}={tuple(given)!r} reaches beyond what the {self.robot}'s gait "
                    f"{self.schedule.name!r} can step: at most {limit:.3g} {unit} (a stance "
                    f"foot stays within the leg's span 2 ℓ while the body moves, "
                    f"envs/task/commands.py)"
                )

    # -- what follows from the arguments ------------------------------------------------------
    @cached_property
    def robot_spec(self) -> Robot:
        """The robot (:class:`~so3loco.controller.Robot`) named by ``robot``."""
        return get_robot(self.robot)

    @property
    def surface_spec(self) -> Surface:
        """The surface (:class:`~so3loco.controller.Surface`) named by ``surface``."""
        return SURFACES[self.surface]

    @property
    def schedule(self):
        """The contact schedule: the maneuver when there is one, else the gait (the robot's
        default for None; a surface the feet must pull on takes the climbing gaits)."""
        if self.maneuver is not None:
            return self.maneuver
        wall = self.surface_spec.f_pull > 0.0
        return get_gait(self.robot, self.gait or DEFAULT_GAIT[self.robot], wall=wall)

    @property
    def fixed_command(self) -> tuple | None:
        """The fixed command: the given one, zero under a maneuver, None when sampled."""
        return (0.0, 0.0, 0.0) if self.maneuver is not None else self.command

    @property
    def command_ranges(self) -> tuple[tuple[float, float], ...]:
        """``(vx, vy, yaw rate)`` ranges: each given one, else the robot's (the climbing ones
        on a wall; none for a maneuver's robot variant without ranges)."""
        wall = self.surface_spec.f_pull > 0.0
        key = f"{self.robot}_wall" if wall else self.robot
        own = COMMAND_RANGES.get(key, ((0.0, 0.0),) * 3) if self.maneuver else COMMAND_RANGES[key]
        given = tuple(getattr(self, name) for name in RANGE_ARGUMENTS)
        return tuple(o if g is None else g for o, g in zip(own, given, strict=True))

    def commands(self) -> CommandSource:
        """A new command source (a standing gait can only hold still)."""
        given = any(getattr(self, name) is not None for name in RANGE_ARGUMENTS)
        owner = "the given" if given else f"the {self.robot}'s"
        schedule = self.schedule
        return CommandSource(
            schedule.name,
            schedule.t_swing <= 0.0,
            self.fixed_command,
            self.command_ranges,
            owner=owner,
        )

    def pushes(self) -> PushSchedule:
        """A new push schedule."""
        return PushSchedule(
            self.push_force, self.push_interval, self.push_duration, self.push_offset
        )

    def randomization(self) -> Randomization:
        """The domain randomization."""
        return Randomization(
            self.mass_scale,
            self.friction,
            self.motor_strength,
            self.leg_mass_scale,
            self.obs_noise,
            self.latency_steps,
        )

    @property
    def joint_gains(self) -> tuple[float, float, float]:
        """``(joint_kp, joint_kd, joint_scale)``."""
        return (self.joint_kp, self.joint_kd, self.joint_scale)

    @property
    def frame(self) -> tuple[int, int]:
        """``(width, height)`` of a rendered frame."""
        return (self.width, self.height)

    @property
    def model_file(self):
        """The robot's :class:`~so3loco.envs.fidelity.mjcf_robot.MJCFRobot` when it was read
        from a model file, else None."""
        return ROBOT_MODELS.get(self.robot)


_JOINT_GAINS = ("joint_kp", "joint_kd", "joint_scale")


def _declared(f: dataclasses.Field) -> Argument:
    meta = dict(f.metadata)
    return Argument(f.name, f.default, meta.pop("doc"), meta.pop("kind"), **meta)


ARGUMENTS: tuple[Argument, ...] = tuple(_declared(f) for f in dataclasses.fields(EnvConfig))
"""The env's arguments, in the signature's order (:class:`EnvConfig`'s fields)."""

_BY_NAME = {a.name: a for a in ARGUMENTS}


def _check_maneuver_fits(
    maneuver: Maneuver, robot: Robot, surface: Surface, terrain: str, level: int
) -> None:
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


def signature() -> inspect.Signature:
    """The env's keyword-only signature (for ``inspect`` and readers' tools)."""
    params = [inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD)]
    params += [
        inspect.Parameter(a.name, inspect.Parameter.KEYWORD_ONLY, default=a.default)
        for a in ARGUMENTS
    ]
    return inspect.Signature(params)


def _cell(value: Any) -> str:
    return "None" if value is None else repr(value) if not isinstance(value, tuple) else str(value)


def arguments_table() -> str:
    """The docstring's ``Arguments`` table: one row per argument, from :data:`ARGUMENTS`."""
    rows = ["| argument | default | meaning |", "|---|---|---|"]
    rows += [f"| {a.name} | {_cell(a.default)} | {a.doc} |" for a in ARGUMENTS]
    return "\n".join(rows)


def add_flag(parser: argparse.ArgumentParser, name: str, **overrides) -> None:
    """``--NAME`` (underscores as dashes) for the env argument ``name``: its default, doc and
    choices from :data:`ARGUMENTS`, ``overrides`` (argparse keywords) over them."""
    a = _BY_NAME[name]
    kwargs: dict[str, Any] = {"default": a.default, "help": a.doc, "dest": name}
    if a.kind == "choice":
        kwargs["choices"] = list(a.valid())
    elif a.kind in ("number", "int"):
        kwargs["type"] = float if a.kind == "number" else int
    elif a.kind == "bool":
        kwargs["action"] = "store_false" if a.default else "store_true"
        kwargs.pop("default")
    kwargs.update(overrides)
    parser.add_argument("--" + name.replace("_", "-"), **kwargs)
