"""Every argument of :class:`~so3loco.envs.LeggedEnv`, declared once.

:data:`ARGUMENTS` lists each argument with its default, the kind of value it takes (a
check of :mod:`so3loco.envs.arguments`, with its bounds or choices) and a one-line doc.
From it follow the env's signature, the ``Arguments`` table of its docstring
(:func:`arguments_table`), the plain checks (:func:`check_declared`; the arguments that need
other arguments to be checked are checked in :mod:`so3loco.envs.env_arguments`) and the
command line's env flags (:func:`add_flag`).
"""

from __future__ import annotations

import argparse
import inspect
from dataclasses import dataclass
from typing import Any

from so3loco.controller import DEFAULT_CONTROLLER

from .actions import ACTION_MODES
from .arguments import check_bool, check_choice, check_int, check_number
from .task.terrains import TERRAINS

__all__ = ["Argument", "ARGUMENTS", "defaults", "arguments_table", "check_declared", "add_flag"]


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


_A = Argument
ARGUMENTS: tuple[Argument, ...] = (
    _A("robot", "quadruped", "a robot's name or a registered ``Robot`` (``register_robot``)"),
    _A("surface", "ground", "the surface", "choice", choices=("ground", "wall")),
    _A("fidelity", "srb", '"srb" (one rigid body, the paper\'s) or "articulated" (legs, leg '
       "controller)", "choice", choices=("srb", "articulated")),
    _A("gait", None, "a gait of the robot (``so3loco.controller.planner.gaits``); "
       "None: its default"),
    _A("action_mode", "residual", "what the action is (Action space above); the default's "
       "zero action is the expert (the NMPC's forces)", "choice", choices=ACTION_MODES),
    _A("expert_labels", False, 'the controller\'s action in ``info["expert_action"]``', "bool"),
    _A("command", None, "a fixed (v_x, v_y, yaw rate); None samples one per episode"),
    _A("vx_range", None, "(min, max) v_x of sampled commands; None: the robot's"),
    _A("vy_range", None, "(min, max) v_y of sampled commands; None: the robot's"),
    _A("yaw_rate_range", None, "(min, max) yaw rate of sampled commands; None: the robot's"),
    _A("push_force", None, "(min, max) N of random 3-D pushes; None: no pushes"),
    _A("push_interval", 1.0, "s between push onsets"),
    _A("push_duration", 0.5, "s a push lasts"),
    _A("push_offset", 0.0, "m from the COM where a push acts (> 0: it carries torque)"),
    _A("residual_scale", 0.2, "residual scale, a fraction of f_max (of τ_max for joints)",
       "number", minimum=0.0),
    _A("nmpc_config", None, "the NMPC's settings (``NMPCConfig``; as controller_config)"),
    _A("controller", DEFAULT_CONTROLLER, "a name of ``so3loco.controller.CONTROLLERS`` or a "
       "controller object"),
    _A("controller_config", None, "the controller's settings; None: its defaults with the "
       "surface's Q̃_p"),
    _A("render_mode", None, '"rgb_array" or None'),
    _A("physics_dt", 1e-3, "MuJoCo step (s); must split the 25 ms period evenly", "number",
       minimum=0.0, exclusive=True),
    _A("mass_scale", None, "domain randomization: payload, (min, max) × the mass"),
    _A("friction", None, "domain randomization: (min, max) ground friction (articulated)"),
    _A("motor_strength", None, "domain randomization: (min, max) × the torque limits "
       "(articulated)"),
    _A("leg_mass_scale", None, "domain randomization: (min, max) × the legs' mass "
       "(articulated)"),
    _A("obs_noise", 0.0, "domain randomization: Gaussian observation noise (std)"),
    _A("latency_steps", 0, "domain randomization: physics steps before new forces act"),
    _A("foothold_hip", None, 'the hip at touch-down in (13), moving at the "commanded" '
       'or the "measured" velocity; None: "commanded" (the paper\'s), but "measured" on '
       'the articulated monopod and biped (``LegDesign.foothold_hip``)', "choice",
       choices=("commanded", "measured")),
    _A("planner", "compiled", 'kept for earlier scripts: "compiled" and "numpy" run the one '
       "planner", "choice", choices=("compiled", "numpy")),
    _A("maneuver", None, 'a name of ``MANEUVERS`` ("backflip", "tall_backflip", '
       '"side_back_flip", "floor_to_wall") or a ``Maneuver``: it replaces gait and command'),
    _A("report_timing", False, 'wall-clock solve times in ``info["mpc"]``', "bool"),
    _A("width", 640, "rendered frame width (pixels)", "int", minimum=16, maximum=1920),
    _A("height", 480, "rendered frame height (pixels)", "int", minimum=16, maximum=1080),
    _A("camera", "follow", '"follow" (tracks the trunk) or "fixed" (looks at the start)',
       "choice", choices=("follow", "fixed")),
    _A("obs_blocks", (), 'optional observation blocks: "joints", "last_action", "height_scan"'),
    _A("privileged_info", False, 'the simulation\'s hidden values in ``info["privileged"]``',
       "bool"),
    _A("command_interval", None, "resample the command every this many seconds "
       "(command=None)"),
    _A("terrain", "flat", "the ground's relief, a name of ``TERRAINS``, drawn at every reset",
       "choice", choices=TERRAINS),
    _A("terrain_level", 0, "difficulty 0 … 9 (settable for a curriculum)", "int", minimum=0,
       maximum=9),
    _A("terrain_aware", True, "the planner sees the terrain; False: it plans for the plane",
       "bool"),
    _A("joint_kp", 60.0, '"joint_pd" stiffness (N m/rad)', "number", minimum=0.0),
    _A("joint_kd", 2.0, '"joint_pd" damping (N m s/rad)', "number", minimum=0.0),
    _A("joint_scale", 0.5, '"joint_pd" target range around the standing pose (rad)', "number",
       minimum=0.0),
    _A("env_id", None, "the id these arguments were registered under (the registry sets it): "
       "an id's robot, surface, fidelity, maneuver and terrain are its own, not overridable"),
)  # fmt: skip
"""The env's arguments, in the signature's order."""

_BY_NAME = {a.name: a for a in ARGUMENTS}


def defaults() -> dict[str, Any]:
    """Each argument's default, by name."""
    return {a.name: a.default for a in ARGUMENTS}


def signature() -> inspect.Signature:
    """The env's keyword-only signature (for ``inspect`` and readers' tools)."""
    params = [inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD)]
    params += [
        inspect.Parameter(a.name, inspect.Parameter.KEYWORD_ONLY, default=a.default)
        for a in ARGUMENTS
    ]
    return inspect.Signature(params)


def bind(kwargs: dict[str, Any]) -> dict[str, Any]:
    """Every argument's value: ``kwargs`` over the defaults; ``TypeError`` naming an unknown
    argument and the valid ones."""
    unknown = sorted(set(kwargs) - set(_BY_NAME))
    if unknown:
        raise TypeError(
            f"LeggedEnv got unexpected keyword arguments {unknown}; valid: {sorted(_BY_NAME)}"
        )
    return {**defaults(), **kwargs}


def check_declared(values: dict[str, Any]) -> dict[str, Any]:
    """``values`` with every argument of a declared kind checked (:meth:`Argument.check`)."""
    return {name: _BY_NAME[name].check(value) for name, value in values.items()}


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
