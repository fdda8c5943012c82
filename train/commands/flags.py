"""What the commands share: the flags' value types (each refuses a bad value naming the flag),
the groups of flags several commands take (the task, the terrain, ``--ray``, the controller),
and the env kwargs they make."""

from __future__ import annotations

import argparse
from pathlib import Path

from so3loco.envs.env_config import add_flag

__all__ = [
    "env_kwargs_of",
    "terrain_kwargs",
    "csv_values",
    "int_list",
    "positive_int",
    "seed_value",
    "episode_seconds",
    "layer_sizes",
    "dataset_id",
    "json_path",
    "task_flags",
    "terrain_flags",
    "ray_flag",
    "controller_flag",
]


def env_kwargs_of(args) -> dict:
    """The env flags of ``train``/``eval`` as env kwargs: domain randomization (fixed
    values), terrain and optional observation blocks."""
    kwargs = {}
    from so3loco.controller import DEFAULT_CONTROLLER

    if getattr(args, "controller", DEFAULT_CONTROLLER) != DEFAULT_CONTROLLER:
        kwargs["controller"] = args.controller
    if getattr(args, "randomize", False):
        kwargs.update(_randomized(args.env_id))
    if args.mass_scale is not None:
        kwargs["mass_scale"] = (args.mass_scale, args.mass_scale)
    if args.friction is not None:
        kwargs["friction"] = (args.friction, args.friction)
    if args.latency_steps:
        kwargs["latency_steps"] = args.latency_steps
    kwargs.update(terrain_kwargs(args))
    if args.obs_blocks:
        kwargs["obs_blocks"] = tuple(args.obs_blocks.split(","))
    return kwargs


def _randomized(env_id: str) -> dict:
    """:data:`~so3loco.envs.task.randomization.RANDOMIZED` for the fidelity of ``env_id``."""
    from gymnasium.envs.registration import registry

    from so3loco.envs.task.randomization import RANDOMIZED

    from ..rollout import resolve_env_id

    fidelity = registry[resolve_env_id(env_id)].kwargs.get("fidelity", "srb")
    return dict(RANDOMIZED[fidelity])


def terrain_kwargs(args) -> dict:
    """``--terrain``, ``--terrain-level``, ``--blind`` as env kwargs (none on flat ground),
    with the command ranges given (``--vx-range`` …)."""
    ranges = {n: getattr(args, n) for n in _RANGES if getattr(args, n, None) is not None}
    if args.terrain in (None, "flat"):
        return ranges
    aware = not args.blind
    return dict(
        terrain=args.terrain, terrain_level=args.terrain_level, terrain_aware=aware, **ranges
    )


def csv_values(flag: str, text: str, kind=int, minimum: float | None = None) -> tuple:
    """A comma-separated list of ``kind`` (int or float), each ``>= minimum`` when given
    (``ValueError`` naming ``flag`` otherwise)."""
    what = {int: "integers", float: "numbers"}[kind]
    if minimum is not None:
        what += f" >= {minimum}"
    try:
        values = tuple(kind(part) for part in text.split(","))
    except ValueError:
        values = ()
    if not values or (minimum is not None and min(values) < minimum):
        raise ValueError(f"{flag} must be comma-separated {what}, got {text!r}")
    return values


def int_list(flag: str, text: str) -> tuple[int, ...]:
    """A comma-separated list of integers >= 1 (counts: envs, workers)."""
    return csv_values(flag, text, int, 1)


def _int_at_least(text: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or value < minimum:
        raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (a count of episodes, rounds, steps, envs)."""
    return _int_at_least(text, 1)


def seed_value(text: str) -> int:
    """argparse type: a seed, an integer ≥ 0 (NumPy's generators take no negative seed)."""
    return _int_at_least(text, 0)


def episode_seconds(text: str) -> float:
    """argparse type: an episode length of at least one control period."""
    from so3loco.envs.registry import CONTROL_PERIOD

    value = _positive_float(text)
    if value < CONTROL_PERIOD:
        raise argparse.ArgumentTypeError(
            f"expected at least one control period, {CONTROL_PERIOD:g} s; got {text!r}"
        )
    return value


def out_path(text: str) -> str:
    """argparse type: an output folder or file, not empty (``--out ''`` wrote into the
    working folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a folder or file name, got an empty one")
    return text


MAX_LAYER = 4096
"""The widest hidden layer ``--net-arch`` takes (two of 10⁸ asked torch for 40 PB)."""


def layer_sizes(text: str) -> tuple[int, ...]:
    """argparse type: hidden layer sizes, integers in [1, :data:`MAX_LAYER`] separated by
    commas (``64,64``)."""
    try:
        sizes = tuple(int(n) for n in text.split(","))
    except ValueError:
        sizes = ()
    if not sizes or min(sizes) < 1 or max(sizes) > MAX_LAYER:
        raise argparse.ArgumentTypeError(
            f"expected layer sizes like 64,64 (integers 1..{MAX_LAYER}), got {text!r}"
        )
    return sizes


def dataset_id(text: str) -> str:
    """argparse type: a Minari dataset id (:func:`~so3loco.train.dataset.check_dataset_id`):
    it names a folder under the datasets' root, checked before anything is written."""
    from ..dataset import check_dataset_id

    try:
        return check_dataset_id(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def json_path(text: str) -> str:
    """argparse type: a file to write JSON to: not a folder, in a folder that exists."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder; give a file name")
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"{str(path.parent)!r} is not a folder")
    return text


def _positive_float(text: str) -> float:
    """argparse type: a finite number > 0 (seconds)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def task_flags(
    parser: argparse.ArgumentParser, from_run: bool = False, seconds: float = 10.0
) -> None:
    """The task of ``train`` and ``eval``, with the same defaults in both (``seconds``: the
    training config's episode length); ``from_run`` (eval): every flag unset by default, the
    task then the run's (:func:`run_task`)."""
    parser.add_argument("--gait", default=None, help="a gait; unset: the robot's default")
    parser.add_argument(
        "--speed",
        type=float,
        default=None,
        help="forward speed command (m/s); unset: "
        + ("the run's" if from_run else "the top of the robot's v_x range (printed)"),
    )
    parser.add_argument("--push", type=float, default=None, help="max push force (N); off if unset")
    parser.add_argument(
        "--seconds",
        type=episode_seconds,
        default=None if from_run else seconds,
        help="episode length (s)" + ("; unset: the run's" if from_run else ""),
    )
    if not from_run:
        parser.add_argument(
            "--randomize",
            action="store_true",
            help="domain randomization per episode: payload ±20 %%, friction 0.5-1.0 and motor "
            "strength 0.85-1.15 (articulated), observation noise 0.01, 1 ms latency "
            "(the flags below override its parts)",
        )
    parser.add_argument(
        "--mass-scale", dest="mass_scale", type=float, default=None, help="payload: mass × s"
    )
    parser.add_argument(
        "--friction", type=float, default=None, help="ground friction (articulated)"
    )
    parser.add_argument(
        "--latency-steps",
        dest="latency_steps",
        type=int,
        default=None if from_run else 0,
        help="physics steps (1 ms) before new forces act",
    )
    terrain_flags(parser, from_run)
    parser.add_argument(
        "--obs-blocks",
        dest="obs_blocks",
        default=None,
        help="optional observation blocks, a comma list (e.g. height_scan,last_action)",
    )


def _pair(text: str) -> tuple[float, float]:
    """argparse type: ``MIN,MAX``, two numbers."""
    parts = text.split(",")
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected MIN,MAX (two numbers), got {text!r}") from None
    return lo, hi


_RANGES = ("vx_range", "vy_range", "yaw_rate_range")


def terrain_flags(parser: argparse.ArgumentParser, from_run: bool = False) -> None:
    for name in _RANGES:  # the command ranges: a command outside them is refused
        add_flag(parser, name, type=_pair, metavar="MIN,MAX")
    add_flag(parser, "terrain", **({"default": None} if from_run else {}))
    add_flag(parser, "terrain_level")
    parser.add_argument(
        "--blind", action="store_true", help="the planner plans for the flat floor (terrain)"
    )


def ray_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--ray",
        nargs="?",
        const="local",
        default=None,
        metavar="ADDRESS",
        help="episodes as Ray tasks: 'local' (the default when given bare) starts Ray here, "
        "'auto' joins a running cluster, or a cluster address; needs the 'ray' extra",
    )


def controller_flag(parser: argparse.ArgumentParser) -> None:
    from so3loco.controller import CONTROLLERS, DEFAULT_CONTROLLER

    parser.add_argument(
        "--controller",
        default=DEFAULT_CONTROLLER,
        choices=sorted(CONTROLLERS),
        help=f"the controller inside the env (the expert and the residual base); default "
        f"{DEFAULT_CONTROLLER}",
    )
