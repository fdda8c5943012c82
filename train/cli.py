"""The so3loco command line.

rollout (expert rollouts, metrics, Minari datasets, GIFs; --ray), paper-fig3, train (bc,
dagger, residual), export (a run as ONNX), eval, plot-learning, report-learning, sweep (a
Ray Tune grid of residual trainings), and bench (nmpc, compiled, controllers, env, vec,
gaits, weights, threads, ray, terrain, robots).
``so3loco COMMAND --help`` for each; ``--import MODULE`` (anywhere) imports a module that
registers robots first.

This module is the dispatcher: each group of commands (``train/commands/``: rollout,
learning, reports, bench) adds its own parsers and the function each one runs.
"""

from __future__ import annotations

import argparse
import sys

from .commands import bench, learning, reports, rollout
from .commands.flags import env_kwargs_of
from .extras import EXTRAS, MissingExtra, require_extra

__all__ = ["main", "build_parser", "env_kwargs_of", "EXTRAS", "MissingExtra", "require_extra"]


def build_parser() -> argparse.ArgumentParser:
    """The ``so3loco`` parser: the top level here, each command's flags from its group."""
    from importlib.metadata import version

    p = argparse.ArgumentParser(prog="so3loco", description=__doc__)
    p.add_argument("--version", action="version", version=f"so3loco {version('so3loco')}")
    sub = p.add_subparsers(dest="command", required=True)
    fmt = dict(formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    for group in (rollout, learning, reports, bench):
        group.add_commands(sub, fmt)
    _document(p)
    return p


_FLAG_HELP = {
    "env_id": "an id, with or without 'so3loco/'",
    "--env": "an env id instead of --robot's SRB id",
    "--robot": "a robot's name",
    "--gait": "a gait; unset: the robot's default",
    "--speed": "forward speed command (m/s)",
    "--push": "max push force (N)",
    "--seconds": "episode length (s)",
    "--episodes": "seeded episodes",
    "--seed": "first seed",
    "--steps": "env steps timed per env",
    "--repeats": "interleaved chunks the steps are split into",
    "--backends": "comma-separated QP back-ends (daqp, osqp)",
    "--formulations": "comma-separated QP forms (condensed, sparse)",
    "--out": "output file or folder",
    "--json": "also write the result as JSON to this file",
    "--quiet": "no progress bar",
}


def _document(parser: argparse.ArgumentParser) -> None:
    """Every subcommand's help shows each flag with a line and its default."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                sub.formatter_class = argparse.ArgumentDefaultsHelpFormatter
                for a in sub._actions:
                    if a.help is None:
                        key = a.option_strings[0] if a.option_strings else a.dest
                        a.help = _FLAG_HELP.get(key, a.dest.replace("_", " "))
                _document(sub)


def _imports(argv: list[str]) -> tuple[list[str], list[str]]:
    """``--import MODULE`` (anywhere, repeatable) out of ``argv``: ``(modules, the rest)``."""
    modules, rest, it = [], [], iter(argv)
    for arg in it:
        if arg == "--import":
            module = next(it, None)
            if module is None:
                raise SystemExit("so3loco: error: --import needs a module name")
            modules.append(module)
        elif arg.startswith("--import="):
            modules.append(arg.split("=", 1)[1])
        else:
            rest.append(arg)
    return modules, rest


def main(argv: list[str] | None = None) -> int:
    """The command line. ``--import MODULE``, anywhere and repeatable, imports a module first:
    one that registers robots (``register_robot``, ``register_mjcf_robot``) makes their ids
    what every command takes (worker processes forked from this one inherit them)."""
    from .imports import import_modules
    from .io import disk_full_message

    modules, argv = _imports(sys.argv[1:] if argv is None else list(argv))
    try:
        import_modules(modules)
    except ValueError as exc:
        print(f"so3loco: error: {exc}", file=sys.stderr)
        return 2
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, MissingExtra) as exc:
        print(f"so3loco: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        message = disk_full_message(exc)
        if message is None and exc.filename is None:
            raise
        if message is None:  # a folder or file the command cannot write or read
            message = f"cannot use {str(exc.filename)!r}: {exc.strerror or exc}"
        print(f"so3loco: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
