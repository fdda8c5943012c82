"""The so3loco command line.

rollout (expert rollouts, metrics, Minari datasets, GIFs; --ray), paper-fig3, train (bc,
dagger, residual), eval, plot-learning, report-learning, report-tables (the docs' result
tables from the results' JSON), sweep (a Ray Tune grid of residual trainings), and bench
(nmpc, compiled, controllers, env, vec, gaits, weights, threads, ray, terrain, robots).
``so3loco COMMAND --help`` for each; ``--import MODULE`` (anywhere) imports a module that
registers robots first.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from so3loco.envs.env_config import add_flag

from .extras import EXTRAS, MissingExtra, require_extra

__all__ = ["main", "EXTRAS", "MissingExtra", "require_extra"]


def _emit(text: str, data, json_path: str | None) -> int:
    """Print a result and, when asked, write it as JSON (atomically)."""
    from .io import write_json

    print(text)
    if json_path:
        write_json(json_path, data)
        print(f"wrote {json_path}")
    return 0


def env_kwargs_of(args) -> dict:
    """The env flags of ``train``/``eval`` as env kwargs: domain randomization (fixed
    values), terrain and optional observation blocks."""
    kwargs = {}
    from so3loco.controller import DEFAULT_CONTROLLER

    if getattr(args, "controller", DEFAULT_CONTROLLER) != DEFAULT_CONTROLLER:
        kwargs["controller"] = args.controller
    if args.mass_scale is not None:
        kwargs["mass_scale"] = (args.mass_scale, args.mass_scale)
    if args.friction is not None:
        kwargs["friction"] = (args.friction, args.friction)
    if args.latency_steps:
        kwargs["latency_steps"] = args.latency_steps
    kwargs.update(_terrain_kwargs(args))
    if args.obs_blocks:
        kwargs["obs_blocks"] = tuple(args.obs_blocks.split(","))
    return kwargs


def _terrain_kwargs(args) -> dict:
    """``--terrain``, ``--terrain-level``, ``--blind`` as env kwargs (none on flat ground),
    with the command ranges given (``--vx-range`` …)."""
    ranges = {n: getattr(args, n) for n in _RANGES if getattr(args, n, None) is not None}
    if args.terrain in (None, "flat"):
        return ranges
    aware = not args.blind
    return dict(terrain=args.terrain, terrain_level=args.terrain_level, terrain_aware=aware,
                **ranges)  # fmt: skip


def _rollout(args) -> int:
    from .episodes import run_expert
    from .io import atomic_write, write_json
    from .rollout import format_table, mean_speed, resolve_env_id, summarise
    from .rundir import claim

    env_id = resolve_env_id(args.env_id)
    env_kwargs = dict(foothold_hip=args.foothold_hip, controller=args.controller)
    env_kwargs.update(_terrain_kwargs(args))
    if args.video:
        env_kwargs.update(width=args.width, height=args.height)
    if args.vy or args.yaw_rate:
        env_kwargs["command"] = (args.speed or 0.0, args.vy, args.yaw_rate)
    if args.dataset:
        require_extra("data", "rollout --dataset")
    if args.video and args.video_format == "mp4":
        require_extra("video", "rollout --video-format mp4")
    out = Path(args.out)
    products = ("metrics.json", "rollout.gif", "rollout.mp4")
    with claim(out, products, overwrite=args.overwrite):
        frames = [] if args.video else None
        task = dict(gait=args.gait, speed=args.speed, push=args.push, episodes=args.episodes)
        task.update(seconds=args.seconds, seed=args.seed, progress=not args.quiet)
        if args.dataset:  # one pass: the dataset's episodes are the metrics' episodes
            from .dataset import record_dataset

            where, logs, wall = record_dataset(
                args.dataset,
                env_id,
                env_kwargs=env_kwargs,
                overwrite=args.overwrite,
                video_frames=frames,
                ray=args.ray,
                **task,
            )
            print(f"wrote Minari dataset {args.dataset!r} at {where}")
        else:
            logs, wall = run_expert(
                env_id, video_frames=frames, env_kwargs=env_kwargs, ray=args.ray, **task
            )
        import gymnasium as gym

        gait = args.gait or gym.make(env_id).unwrapped.gait.name
        metrics = summarise(
            env_id,
            gait,
            logs,
            wall,
            speed=args.speed,
            push_max_n=args.push,
            seconds=args.seconds,
            foothold_hip=args.foothold_hip,
            controller=args.controller,
            command=[args.speed, args.vy, args.yaw_rate],
            mean_speed=mean_speed(logs, args.seconds),
            dataset=args.dataset,
        )
        if frames:
            import imageio.v2 as imageio

            # the frames are every second step: 20 per simulated second
            if args.video_format == "mp4":
                path = out / "rollout.mp4"
                atomic_write(
                    path,
                    lambda tmp: imageio.mimsave(
                        tmp, frames, format="FFMPEG", fps=20, macro_block_size=8
                    ),
                )
            else:
                path = out / "rollout.gif"
                gif = imageio.mimsave("<bytes>", frames, format="GIF", duration=0.05, loop=0)
                atomic_write(path, lambda tmp: Path(tmp).write_bytes(gif))
            print(f"wrote {path}")
        write_json(out / "metrics.json", metrics)  # last: its presence means the run completed
        print(format_table(metrics))
        print(f"wrote {out / 'metrics.json'}")
    return 0


def _train(args) -> int:
    """``train bc|dagger|residual``: each parser has its own flags (``build_parser``)."""
    require_extra("train", f"so3loco train {args.algo}")
    dataset = getattr(args, "dataset", None)
    resume = getattr(args, "resume", False)
    if dataset:
        require_extra("data", "train bc --dataset")
    if resume and args.overwrite:
        raise ValueError("--resume continues the run in --out; it cannot go with --overwrite")
    if getattr(args, "ray", None) and dataset:
        raise ValueError(
            "--ray runs the expert's rollouts as Ray tasks; bc --dataset rolls out nothing"
        )

    tiny = args.tiny
    if args.speed is None and not dataset:
        args.speed = default_speed(args.env_id)
        print(f"speed: {args.speed} m/s (the top of {args.env_id}'s v_x range; --speed to "
              f"choose)")  # fmt: skip
    if args.algo in ("bc", "dagger"):
        from .dagger import DaggerConfig, train_dagger

        if dataset:
            from .dagger import train_bc_from_dataset

            train_bc_from_dataset(
                dataset,
                args.env_id,
                args.out,
                epochs=2 if tiny else args.epochs,
                seed=args.seed,
                overwrite=args.overwrite,
            )
        else:
            cfg = DaggerConfig(
                env_id=args.env_id,
                gait=args.gait,
                speed=args.speed,
                push=args.push,
                rounds=1 if args.algo == "bc" else (2 if tiny else args.rounds),
                episodes_per_round=1 if tiny else args.episodes,
                seconds=0.5 if tiny else args.seconds,
                env_kwargs=tuple(env_kwargs_of(args).items()),
                epochs=2 if tiny else args.epochs,
                seed=args.seed,
                out=args.out,
                net_arch=args.net_arch,
            )
            train_dagger(cfg, not args.quiet, args.overwrite, resume, ray=args.ray)
    else:
        from .residual import ResidualConfig, train_residual

        cfg = ResidualConfig(
            env_id=args.env_id,
            algo=args.rl_algo,
            gait=args.gait,
            speed=args.speed,
            push=args.push,
            seconds=0.5 if tiny else args.seconds,
            action_mode=args.action_mode,
            env_kwargs=tuple(env_kwargs_of(args).items()),
            timesteps=256 if tiny else args.timesteps,
            n_envs=args.n_envs,  # tiny runs keep the worker processes too
            workers=args.workers,
            torch_threads=args.torch_threads,
            ppo_rollout=args.ppo_rollout,
            seed=args.seed,
            out=args.out,
            checkpoint_every=128 if tiny else args.checkpoint_every,
        )
        train_residual(cfg, not args.quiet, args.overwrite, resume)
    print(f"wrote {args.out}")
    return 0


def _eval(args) -> int:
    require_extra("train", "so3loco eval (loading a trained policy)")
    from .evaluate import evaluate
    from .io import write_json

    run = _run_task(args.policy)
    env_id = args.env_id or run.get("env_id")
    if env_id is None:
        raise ValueError(
            f"{args.policy!r} has no train.json beside it to take the task from: give ENV_ID"
        )
    given = {k: getattr(args, k) for k in ("gait", "speed", "push", "seconds")}
    task = {k: run.get(k) if v is None else v for k, v in given.items()}
    task["seconds"] = task["seconds"] or 10.0
    if task["speed"] is None:
        task["speed"] = default_speed(env_id)
    env_kwargs = {} if args.env_id and args.env_id != run.get("env_id") else dict(
        (k, tuple(v) if isinstance(v, list) else v) for k, v in run.get("env_kwargs", [])
    )  # fmt: skip
    if args.terrain is not None:  # a terrain given replaces the run's
        for k in ("terrain", "terrain_level", "terrain_aware"):
            env_kwargs.pop(k, None)
    env_kwargs.update(env_kwargs_of(args))
    source = " (the run's unless a flag said otherwise)" if run else ""
    print(
        f"task: {env_id}, gait {task['gait'] or 'default'}, {task['speed']} m/s, pushes up "
        f"to {task['push'] or 0} N, {task['seconds']} s episodes, {env_kwargs}{source}"
    )
    r = evaluate(
        args.policy,
        env_id,
        episodes=args.episodes,
        seed=args.seed,
        env_kwargs=env_kwargs,
        progress=not args.quiet,
        ray=args.ray,
        **task,
    )
    p, e = r["policy"], r["expert"]
    print(f"{'':<22} {'policy':>10} {'NMPC expert':>12}")
    for key in ("mean_return", "falls", "rmse_velocity", "rmse_orientation", "ms_per_action"):
        print(f"{key:<22} {p[key]:>10.4g} {e[key]:>12.4g}")
    print(
        f"return fraction {r['return_fraction']:.3f}, "
        f"speed-up per action {r['speedup_per_action']:.3g}x"
    )
    if args.json:
        write_json(args.json, r)
        print(f"wrote {args.json}")
    return 0


def _run_task(policy: str) -> dict:
    """The task a policy was trained on: the ``config`` of the ``train.json`` of its run
    folder (the folder itself, or the one a ``student.zip`` is in); empty when there is none."""
    from .io import read_json

    folder = Path(policy)
    folder = folder if folder.is_dir() else folder.parent
    meta = folder / "train.json"
    return dict(read_json(meta, "the run's train.json").get("config", {})) if meta.is_file() else {}


def default_speed(env_id: str) -> float:
    """The forward speed a task runs at when none is given: the top of the id's v_x range."""
    import gymnasium as gym

    from .rollout import resolve_env_id

    env = gym.make(resolve_env_id(env_id))
    return float(env.unwrapped.command_ranges[0][1])


def _report_learning(args) -> int:
    from .io import atomic_write
    from .report import comparison_plot, learning_tables

    text = learning_tables(args.evals)
    if args.png:
        print(f"wrote {comparison_plot(args.evals, args.png)}")
    if args.out:
        atomic_write(Path(args.out), lambda tmp: Path(tmp).write_text(text))
        print(f"wrote {args.out}")
    else:
        print(text)
    return 0


def _report_tables(args) -> int:
    from .tables import DOCUMENTS, report_tables

    root = Path(args.root)
    missing = [d for d in DOCUMENTS if not (root / d).is_file()]
    if missing:
        print(f"so3loco report-tables: --root {args.root!r} lacks {missing}", file=sys.stderr)
        return 2
    try:
        stale = report_tables(root, check=args.check)
    except ValueError as e:
        print(f"so3loco report-tables: {e}", file=sys.stderr)
        return 2
    if args.check:
        for item in stale:
            print(f"stale table: {item}", file=sys.stderr)
        return 1 if stale else 0
    print("\n".join(f"rewrote {item}" for item in stale) or "every table is current")
    return 0


def _plot_learning(args) -> int:
    require_extra("train", "so3loco plot-learning (reading tensorboard logs)")
    from .plots import plot_learning, steps_to_return

    path = plot_learning(args.rl or [], args.dagger or [], args.out)
    print(f"wrote {path}")
    if args.passes is not None:
        for run in args.rl or []:
            step = steps_to_return(run, args.passes)
            print(f"{run}: training return passes {args.passes:g} at step {step}")
    return 0


def _fig3(args) -> int:
    from .fig3 import paper_fig3
    from .rollout import format_table
    from .rundir import claim

    with claim(args.out, ("fig3.png", "fig3.json"), overwrite=args.overwrite):
        metrics = paper_fig3(
            args.out, env_id=args.env, seconds=args.seconds, seed=args.seed, progress=not args.quiet
        )
    print(format_table(metrics))
    print(f"wrote {Path(args.out) / 'fig3.png'} and {Path(args.out) / 'fig3.json'}")
    return 0


def _bench(args) -> int:
    from .bench import bench_nmpc, format_bench

    result = bench_nmpc(
        robot=args.robot,
        gait=args.gait,
        backends=tuple(args.backends.split(",")),
        formulations=tuple(args.formulations.split(",")),
        speed=args.speed,
        push=args.push,
        seconds=args.seconds,
        seed=args.seed,
        progress=not args.quiet,
        env=args.env,
        controllers=tuple(args.controllers.split(",")),
    )
    return _emit(format_bench(result), result, args.json)


def _bench_env(args) -> int:
    from .bench import bench_env, format_bench_env

    result = bench_env(
        args.env_id,
        steps=args.steps,
        seed=args.seed,
        gait=args.gait,
        speed=args.speed,
        repeats=args.repeats,
    )
    return _emit(format_bench_env(result), result, args.json)


def _sweep(args) -> int:
    from .sweep import SweepConfig, format_sweep, sweep

    masses = _csv("--mass-scales", args.mass_scales, float)
    masses = tuple(None if m == 1.0 else m for m in masses)
    seeds = _csv("--seeds", args.seeds, int)
    cfg = SweepConfig(
        env_id=args.env_id,
        algos=tuple(args.algos.split(",")),
        residual_scales=_csv("--residual-scales", args.residual_scales, float),
        mass_scales=masses,
        seeds=seeds,
        timesteps=args.timesteps,
        n_envs=args.n_envs,
        speed=args.speed,
        push=args.push,
        seconds=args.seconds,
        eval_episodes=args.eval_episodes,
        cpus_per_trial=args.cpus_per_trial,
        out=args.out,
    )
    for algo in cfg.algos:
        if algo not in ("ppo", "sac"):
            raise ValueError(f"unknown algorithm {algo!r} in --algos; valid: ['ppo', 'sac']")
    summary = sweep(cfg, ray=args.ray or "local", progress=not args.quiet, overwrite=args.overwrite)
    print(format_sweep(summary))
    print(f"wrote {args.out}/sweep.json and sweep.md")
    return 0


def _bench_vec(args) -> int:
    from .bench_vec import bench_vec, format_bench_vec

    result = bench_vec(
        args.env_id,
        num_envs=_int_list("--num-envs", args.num_envs),
        workers=_int_list("--workers", args.workers),
        env_steps=args.env_steps,
        repeats=args.repeats,
        speed=args.speed,
        seed=args.seed,
        progress=not args.quiet,
        spin_waits=(None,)
        if args.spin_wait is None
        else _csv("--spin-wait", args.spin_wait, float, 0.0),
    )
    return _emit(format_bench_vec(result), result, args.json)


def _bench_compiled(args) -> int:
    from .bench import bench_compiled, format_compiled

    rows = bench_compiled(args.seconds, args.seed, progress=not args.quiet)
    return _emit(format_compiled(rows), rows, args.json)


def _bench_threads(args) -> int:
    from .bench import bench_threads, format_bench_threads

    result = bench_threads(args.robot, args.seconds, args.seed, progress=not args.quiet)
    return _emit(format_bench_threads(result), result, args.json)


def _bench_controllers(args) -> int:
    from .bench_controllers import bench_controllers, format_controllers

    result = bench_controllers(
        tasks=tuple(args.tasks.split(",")),
        variants=tuple(args.variants.split(",")),
        episodes=args.episodes,
        seed=args.seed,
        progress=not args.quiet,
    )
    return _emit(format_controllers(result), result, args.json)


def _bench_ray(args) -> int:
    require_extra("ray", "so3loco bench ray")
    from .bench_ray import bench_ray, format_bench_ray

    result = bench_ray(
        args.env_id,
        workers=_int_list("--workers", args.workers),
        episodes=args.episodes,
        seconds=args.seconds,
        seed=args.seed,
        cores_per_node=args.cores_per_node,
        progress=not args.quiet,
        repeats=args.repeats,
    )
    return _emit(format_bench_ray(result), result, args.json)


def _bench_weights(args) -> int:
    from .weights import bench_weights, format_weights

    rows = bench_weights(
        episodes=args.episodes, seconds=args.seconds, progress=not args.quiet, ray=args.ray
    )
    return _emit(format_weights(rows), rows, args.json)


def _bench_terrain(args) -> int:
    from .bench_terrain import TERRAIN_CASES, bench_terrain, format_terrain

    cases = TERRAIN_CASES
    if args.terrains is not None:
        known = dict(TERRAIN_CASES)
        names = args.terrains.split(",")
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ValueError(f"unknown terrain(s) {unknown}; valid: {list(known)}")
        cases = tuple((n, known[n]) for n in names)
    if args.levels is not None:
        levels = _csv("--levels", args.levels, int, minimum=0)
        cases = tuple((n, levels) for n, _ in cases)
    rows = bench_terrain(
        args.env_id, cases, args.episodes, args.seconds, args.speed, progress=not args.quiet,
        ray=args.ray,
    )  # fmt: skip
    return _emit(format_terrain(rows), rows, args.json)


def _bench_robots(args) -> int:
    from .bench_robots import bench_robots, format_robots

    rows = bench_robots(
        tuple(args.ids.split(",")), episodes=args.episodes, seconds=args.seconds,
        seed=args.seed, progress=not args.quiet,
    )  # fmt: skip
    return _emit(format_robots(rows), rows, args.json)


def _bench_gaits(args) -> int:
    from .gaits_report import bench_gaits, format_gaits

    rows = bench_gaits(
        episodes=args.episodes,
        seconds=args.seconds,
        progress=not args.quiet,
        fidelity=args.fidelity,
        force_reference=args.force_reference,
        ray=args.ray,
    )
    return _emit(format_gaits(rows), rows, args.json)


def _csv(flag: str, text: str, kind=int, minimum: float | None = None) -> tuple:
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


def _int_list(flag: str, text: str) -> tuple[int, ...]:
    """A comma-separated list of integers >= 1 (counts: envs, workers)."""
    return _csv(flag, text, int, 1)


def _int_at_least(text: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or value < minimum:
        raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {text!r}")
    return value


def _positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (a count of episodes, rounds, steps, envs)."""
    return _int_at_least(text, 1)


def _seed(text: str) -> int:
    """argparse type: a seed, an integer ≥ 0 (NumPy's generators take no negative seed)."""
    return _int_at_least(text, 0)


def _episode_seconds(text: str) -> float:
    """argparse type: an episode length of at least one control period."""
    from so3loco.envs.registry import CONTROL_PERIOD

    value = _positive_float(text)
    if value < CONTROL_PERIOD:
        raise argparse.ArgumentTypeError(
            f"expected at least one control period, {CONTROL_PERIOD:g} s; got {text!r}"
        )
    return value


def _layer_sizes(text: str) -> tuple[int, ...]:
    """argparse type: hidden layer sizes, integers ≥ 1 separated by commas (``64,64``)."""
    try:
        sizes = tuple(int(n) for n in text.split(","))
    except ValueError:
        sizes = ()
    if not sizes or min(sizes) < 1:
        raise argparse.ArgumentTypeError(
            f"expected layer sizes like 64,64 (integers >= 1), got {text!r}"
        )
    return sizes


_DATASET_ID = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_-]*(/[A-Za-z0-9_][A-Za-z0-9_-]*)*-v[0-9]+")


def _dataset_id(text: str) -> str:
    """argparse type: a Minari dataset id, ``namespace/name-vN`` (relative, no ``..``): it
    names a folder under the datasets' root, checked before anything is written."""
    if not _DATASET_ID.fullmatch(text):
        raise argparse.ArgumentTypeError(
            f"expected a dataset id like so3loco/trot-v0 (letters, digits, _, - and /, then "
            f"-v and a version), got {text!r}"
        )
    return text


def _json_path(text: str) -> str:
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


def _task_flags(parser: argparse.ArgumentParser, from_run: bool = False) -> None:
    """The task of ``train`` and ``eval``, with the same defaults in both; ``from_run``
    (eval): every flag unset by default, the task then the run's (:func:`_run_task`)."""
    parser.add_argument("--gait", default=None, help="a gait; unset: the robot's default")
    parser.add_argument(
        "--speed", type=float, default=None,
        help="forward speed command (m/s); unset: " + (
            "the run's" if from_run else "the top of the robot's v_x range (printed)"),
    )  # fmt: skip
    parser.add_argument("--push", type=float, default=None, help="max push force (N); off if unset")
    parser.add_argument(
        "--seconds", type=_episode_seconds, default=None if from_run else 10.0,
        help="episode length (s)" + ("; unset: the run's" if from_run else ""),
    )  # fmt: skip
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
    _terrain_flags(parser, from_run)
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


def _terrain_flags(parser: argparse.ArgumentParser, from_run: bool = False) -> None:
    for name in _RANGES:  # the command ranges: a command outside them is refused
        add_flag(parser, name, type=_pair, metavar="MIN,MAX")
    add_flag(parser, "terrain", **({"default": None} if from_run else {}))
    add_flag(parser, "terrain_level")
    parser.add_argument(
        "--blind", action="store_true", help="the planner plans for the flat floor (terrain)"
    )


def _ray_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--ray",
        nargs="?",
        const="local",
        default=None,
        metavar="ADDRESS",
        help="episodes as Ray tasks: 'local' (the default when given bare) starts Ray here, "
        "'auto' joins a running cluster, or a cluster address; needs the 'ray' extra",
    )


def _controller_flag(parser: argparse.ArgumentParser) -> None:
    from so3loco.controller import CONTROLLERS, DEFAULT_CONTROLLER

    parser.add_argument(
        "--controller",
        default=DEFAULT_CONTROLLER,
        choices=sorted(CONTROLLERS),
        help=f"the controller inside the env (the expert and the residual base); default "
        f"{DEFAULT_CONTROLLER}",
    )


def build_parser() -> argparse.ArgumentParser:
    from importlib.metadata import version

    from so3loco.envs import ACTION_MODES

    p = argparse.ArgumentParser(prog="so3loco", description=__doc__)
    p.add_argument("--version", action="version", version=f"so3loco {version('so3loco')}")
    sub = p.add_subparsers(dest="command", required=True)

    fmt = dict(formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    r = sub.add_parser("rollout", help="run the expert controller and write metrics.json", **fmt)
    r.add_argument("env_id", help="an id, with or without 'so3loco/'")
    r.add_argument("--gait", default=None, help="a gait; unset: the robot's default")
    r.add_argument("--speed", type=float, default=None, help="forward speed command v_x (m/s)")
    r.add_argument("--vy", type=float, default=0.0, help="lateral speed command (m/s)")
    r.add_argument("--yaw-rate", dest="yaw_rate", type=float, default=0.0, help="yaw rate (rad/s)")
    r.add_argument("--push", type=float, default=None, help="max push force (N); off if unset")
    r.add_argument("--episodes", type=_positive_int, default=1, help="seeded episodes")
    r.add_argument("--seconds", type=_episode_seconds, default=10.0, help="episode length (s)")
    r.add_argument("--seed", type=_seed, default=0, help="first seed")
    r.add_argument("--out", default="runs/rollout", help="folder for metrics.json (and the GIF)")
    r.add_argument("--video", action="store_true", help="also write the first episode's video")
    r.add_argument(
        "--video-format",
        dest="video_format",
        default="gif",
        choices=["gif", "mp4"],
        help="rollout.gif, or rollout.mp4 (needs the 'video' extra)",
    )
    for name, size in (("width", 320), ("height", 240)):  # GIFs of a few MB: half the env's
        add_flag(r, name, default=size, help=f"the video's frame {name} (pixels)")
    r.add_argument(
        "--dataset",
        type=_dataset_id,
        default=None,
        help="also record a Minari dataset of this id (namespace/name-vN)",
    )
    r.add_argument(
        "--overwrite", action="store_true", help="replace the results in --out (and the dataset)"
    )
    _ray_flag(r)
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    add_flag(r, "foothold_hip")
    _controller_flag(r)
    _terrain_flags(r)
    r.set_defaults(func=_rollout)

    f = sub.add_parser("paper-fig3", help="reproduce the paper's Fig. 3", **fmt)
    f.add_argument("--out", default="results/fig3", help="folder for fig3.png and fig3.json")
    f.add_argument("--env", default="so3loco/QuadrupedSRB-v0", help="the env id")
    f.add_argument("--seconds", type=_episode_seconds, default=10.0, help="episode length (s)")
    f.add_argument("--seed", type=_seed, default=0, help="the episode's seed")
    f.add_argument("--quiet", action="store_true", help="no progress bar")
    f.add_argument("--overwrite", action="store_true", help="replace the results in --out")
    f.set_defaults(func=_fig3)

    t = sub.add_parser("train", help="train bc | dagger | residual", **fmt)
    tsub = t.add_subparsers(dest="algo", required=True, metavar="{bc,dagger,residual}")

    def trainer(name: str, help: str) -> argparse.ArgumentParser:
        """``train NAME``: the flags every training run has."""
        q = tsub.add_parser(name, help=help, **fmt)
        q.add_argument("env_id", help="an id, with or without 'so3loco/'")
        _task_flags(q)
        q.add_argument("--seed", type=_seed, default=0, help="training seed")
        q.add_argument("--out", default="runs/train", help="run folder")
        q.add_argument("--tiny", action="store_true", help="a tiny budget (what the tests run)")
        q.add_argument("--quiet", action="store_true", help="no progress bar")
        q.add_argument(
            "--overwrite", action="store_true", help="start again in an --out with a run"
        )
        q.set_defaults(func=_train)
        return q

    def resume_flag(q: argparse.ArgumentParser) -> None:
        q.add_argument(
            "--resume",
            action="store_true",
            help="continue the run in --out from its newest checkpoint",
        )

    def student_flags(q: argparse.ArgumentParser) -> None:
        q.add_argument("--episodes", type=_positive_int, default=4,
                       help="expert episodes (per round for dagger)")  # fmt: skip
        q.add_argument("--epochs", type=_positive_int, default=30, help="student epochs per round")
        q.add_argument(
            "--net-arch",
            dest="net_arch",
            type=_layer_sizes,
            default="64,64",
            help="student hidden sizes",
        )
        _ray_flag(q)

    bc = trainer("bc", "a student cloned from the expert's rollouts or a Minari dataset")
    bc.add_argument(
        "--dataset",
        type=_dataset_id,
        default=None,
        help="a Minari dataset (its id) instead of rollouts",
    )
    student_flags(bc)
    dg = trainer("dagger", "a student trained by DAgger, the expert labelling its states")
    resume_flag(dg)
    dg.add_argument("--rounds", type=_positive_int, default=4, help="dagger rounds")
    student_flags(dg)
    rs = trainer("residual", "an RL policy (PPO or SAC) on top of the controller")
    resume_flag(rs)
    rs.add_argument("--rl-algo", dest="rl_algo", default="ppo", choices=["ppo", "sac"],
                    help="the RL algorithm")  # fmt: skip
    rs.add_argument(
        "--action-mode",
        dest="action_mode",
        default="residual",
        choices=list(ACTION_MODES),
        help="residual on the controller, all forces from scratch, joint targets from "
        "scratch or joint torques on the leg controller (articulated ids)",
    )
    rs.add_argument("--timesteps", type=_positive_int, default=100_000, help="RL env steps")
    rs.add_argument("--n-envs", dest="n_envs", type=_positive_int, default=2, help="parallel envs")
    rs.add_argument(
        "--workers",
        type=_positive_int,
        default=None,
        help="processes the envs are stepped in (default one per core, at most n-envs)",
    )
    rs.add_argument(
        "--torch-threads",
        dest="torch_threads",
        type=_positive_int,
        default=None,
        help="torch's threads (default: the cores the env processes leave, at least 1)",
    )
    rs.add_argument(
        "--ppo-rollout",
        dest="ppo_rollout",
        type=_positive_int,
        default=2048,
        help="PPO: env steps per update over all envs (each env takes ceil(rollout / "
        "n-envs)); the same updates whatever --n-envs",
    )
    rs.add_argument(
        "--checkpoint-every",
        dest="checkpoint_every",
        type=_positive_int,
        default=50_000,
        help="env steps between checkpoints (what --resume starts from)",
    )

    ev = sub.add_parser("eval", help="evaluate a policy beside the expert on the same seeds", **fmt)
    ev.add_argument("policy", help="a student.zip or a train residual run folder")
    ev.add_argument(
        "env_id", nargs="?", default=None,
        help="an id, with or without 'so3loco/'; unset: the run's (its train.json)",
    )  # fmt: skip
    ev.add_argument("--episodes", type=_positive_int, default=10, help="seeded episodes")
    ev.add_argument("--seed", type=_seed, default=10_000, help="first seed")
    _task_flags(ev, from_run=True)
    ev.add_argument("--json", type=_json_path, default=None, help="also write the result as JSON")
    ev.add_argument("--quiet", action="store_true", help="no progress bar")
    _controller_flag(ev)
    _ray_flag(ev)
    ev.set_defaults(func=_eval)

    pl = sub.add_parser("plot-learning", help="learning curves of training runs as a PNG")
    pl.add_argument("--rl", nargs="*", help="run directories of train residual")
    pl.add_argument("--dagger", nargs="*", help="run directories of train dagger")
    pl.add_argument("--out", default="results/learning/curves.png")
    pl.add_argument(
        "--passes", type=float, default=None, help="print the step each RL run's return passes this"
    )
    pl.set_defaults(func=_plot_learning)

    rl = sub.add_parser("report-learning", help="markdown tables from eval --json files")
    rl.add_argument("evals", nargs="+", help="files written by so3loco eval --json")
    rl.add_argument("--out", default=None, help="markdown file (default: print)")
    rl.add_argument("--png", default=None, help="also a bar plot of the comparison")
    rl.set_defaults(func=_report_learning)

    rt = sub.add_parser(
        "report-tables",
        help="the README's and docs' marked result tables, made from results/*.json",
    )
    rt.add_argument("--root", default=".", help="the repository's root (default: here)")
    rt.add_argument(
        "--check", action="store_true", help="change nothing; exit 1 naming the stale tables"
    )
    rt.set_defaults(func=_report_tables)

    sw = sub.add_parser(
        "sweep", help="a Ray Tune grid of residual-training settings, each trial evaluated"
    )
    sw.add_argument("env_id", nargs="?", default="QuadrupedSRB-v0")
    sw.add_argument("--algos", default="ppo", help="comma-separated: ppo,sac")
    sw.add_argument("--residual-scales", dest="residual_scales", default="0.2")
    sw.add_argument(
        "--mass-scales", dest="mass_scales", default="1", help="fixed payloads; 1: nominal"
    )
    sw.add_argument("--seeds", default="0", help="comma-separated training seeds")
    sw.add_argument("--timesteps", type=_positive_int, default=100_000)
    sw.add_argument("--n-envs", dest="n_envs", type=_positive_int, default=2)
    sw.add_argument("--speed", type=float, default=1.0)
    sw.add_argument("--push", type=float, default=None)
    sw.add_argument("--seconds", type=_episode_seconds, default=10.0)
    sw.add_argument("--eval-episodes", dest="eval_episodes", type=_positive_int, default=10)
    sw.add_argument("--cpus-per-trial", dest="cpus_per_trial", type=_positive_int, default=1)
    sw.add_argument("--out", default="runs/sweep")
    sw.add_argument("--overwrite", action="store_true")
    sw.add_argument("--quiet", action="store_true")
    _ray_flag(sw)
    sw.set_defaults(func=_sweep)

    b = sub.add_parser("bench", help="benchmarks")
    bsub = b.add_subparsers(dest="what", required=True)
    bn = bsub.add_parser("nmpc", help="NMPC solve time per formulation and back-end")
    bn.add_argument("--robot", default="quadruped")
    bn.add_argument("--env", default=None, help="an env id instead of --robot's SRB id")
    bn.add_argument("--gait", default=None)
    bn.add_argument("--backends", default="daqp,osqp")
    bn.add_argument("--formulations", default="condensed,sparse")
    bn.add_argument("--speed", type=float, default=1.5)
    bn.add_argument("--push", type=float, default=100.0)
    bn.add_argument("--seconds", type=_episode_seconds, default=10.0)
    bn.add_argument("--seed", type=_seed, default=0)
    bn.add_argument(
        "--controllers",
        default="nmpc",
        help="comma-separated controllers to time on the recorded problems (nmpc,convex_mpc)",
    )
    bn.add_argument("--json", type=_json_path, default=None)
    bn.add_argument("--quiet", action="store_true")
    bn.set_defaults(func=_bench)
    be = bsub.add_parser("env", help="env steps/s with the NMPC in the loop and with a zero action")
    be.add_argument("env_id")
    be.add_argument("--gait", default=None)
    be.add_argument("--speed", type=float, default=None)
    be.add_argument("--steps", type=_positive_int, default=400)
    be.add_argument("--repeats", type=_positive_int, default=5)
    be.add_argument("--seed", type=_seed, default=0)
    be.add_argument("--json", type=_json_path, default=None)
    be.set_defaults(func=_bench_env)
    bv = bsub.add_parser("vec", help="env steps/s of the native vector env beside the single env")
    bv.add_argument("env_id")
    bv.add_argument("--num-envs", dest="num_envs", default="1,16,64,256", help="comma-separated N")
    bv.add_argument("--workers", default="1,2", help="comma-separated worker processes")
    bv.add_argument(
        "--spin-wait",
        dest="spin_wait",
        default=None,
        help="comma-separated seconds a waiting process polls before it sleeps, one row each "
        "for W > 1 (default: the vector env's own)",
    )
    bv.add_argument("--env-steps", dest="env_steps", type=_positive_int, default=4000)
    bv.add_argument("--repeats", type=_positive_int, default=3)
    bv.add_argument("--speed", type=float, default=1.0)
    bv.add_argument("--seed", type=_seed, default=0)
    bv.add_argument("--json", type=_json_path, default=None)
    bv.add_argument("--quiet", action="store_true")
    bv.set_defaults(func=_bench_vec)
    from .bench_controllers import TASKS, VARIANTS

    bc = bsub.add_parser(
        "controllers", help="the NMPC beside the Euler-angle convex MPC on every task (Why SO(3))"
    )
    bc.add_argument("--tasks", default=",".join(TASKS), help="comma-separated tasks")
    bc.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated variants")
    bc.add_argument("--episodes", type=_positive_int, default=10, help="seeds per task and variant")
    bc.add_argument("--seed", type=_seed, default=0, help="first seed")
    bc.add_argument("--json", type=_json_path, default=None)
    bc.add_argument("--quiet", action="store_true")
    bc.set_defaults(func=_bench_controllers)
    bcp = bsub.add_parser(
        "compiled",
        help="the NMPC with DAQP inside its compiled loop beside DAQP called from Python",
    )
    bcp.add_argument(
        "--seconds", type=_episode_seconds, default=10.0, help="recorded episode length (s)"
    )
    bcp.add_argument("--seed", type=_seed, default=0)
    bcp.add_argument("--json", type=_json_path, default=None)
    bcp.add_argument("--quiet", action="store_true")
    bcp.set_defaults(func=_bench_compiled)
    bt = bsub.add_parser(
        "threads", help="NMPC solve time with one BLAS thread inside solves and without"
    )
    bt.add_argument("--robot", default="quintaped")
    bt.add_argument("--seconds", type=_episode_seconds, default=5.0)
    bt.add_argument("--seed", type=_seed, default=0)
    bt.add_argument("--json", type=_json_path, default=None)
    bt.add_argument("--quiet", action="store_true")
    bt.set_defaults(func=_bench_threads)
    br = bsub.add_parser("ray", help="expert-label throughput with 1, 2, ... local Ray workers")
    br.add_argument("env_id", nargs="?", default="QuadrupedSRB-v0")
    br.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    br.add_argument("--episodes", type=_positive_int, default=8)
    br.add_argument("--seconds", type=_episode_seconds, default=5.0)
    br.add_argument("--seed", type=_seed, default=0)
    br.add_argument("--repeats", type=_positive_int, default=3, help="timed runs per count")
    br.add_argument(
        "--cores-per-node",
        dest="cores_per_node",
        type=_positive_int,
        default=2,
        help="cores per node of the cluster estimate",
    )
    br.add_argument("--json", type=_json_path, default=None)
    br.add_argument("--quiet", action="store_true")
    br.set_defaults(func=_bench_ray)
    bw = bsub.add_parser("weights", help="ablation of the force weight and force reference")
    bw.add_argument("--episodes", type=_positive_int, default=5)
    bw.add_argument("--seconds", type=_episode_seconds, default=10.0)
    bw.add_argument("--json", type=_json_path, default=None)
    bw.add_argument("--quiet", action="store_true")
    _ray_flag(bw)
    bw.set_defaults(func=_bench_weights)
    btr = bsub.add_parser(
        "terrain", help="the NMPC alone on each terrain and level, blind and terrain-aware"
    )
    btr.add_argument("env_id", nargs="?", default="Quadruped-v0")
    btr.add_argument("--terrains", default=None, help="comma list (default: the README's)")
    btr.add_argument("--levels", default=None, help="comma list of levels 0-9 for each terrain")
    btr.add_argument("--episodes", type=_positive_int, default=20)
    btr.add_argument("--seconds", type=_episode_seconds, default=20.0)
    btr.add_argument("--speed", type=float, default=1.0)
    btr.add_argument("--json", type=_json_path, default=None)
    btr.add_argument("--quiet", action="store_true")
    _ray_flag(btr)
    btr.set_defaults(func=_bench_terrain)
    from .bench_robots import ROBOT_IDS

    bro = bsub.add_parser("robots", help="the real robots (model files) under the NMPC")
    bro.add_argument("--ids", default=",".join(ROBOT_IDS), help="comma-separated ids")
    bro.add_argument("--episodes", type=_positive_int, default=10, help="seeds per row")
    bro.add_argument("--seconds", type=_episode_seconds, default=20.0, help="episode length (s)")
    bro.add_argument("--seed", type=_seed, default=0, help="first seed")
    bro.add_argument("--json", type=_json_path, default=None)
    bro.add_argument("--quiet", action="store_true")
    bro.set_defaults(func=_bench_robots)
    bg = bsub.add_parser("gaits", help="every gait of every SRB robot at its top speed")
    bg.add_argument("--episodes", type=_positive_int, default=5)
    bg.add_argument("--fidelity", default="srb", help="srb or articulated")
    bg.add_argument(
        "--force-reference",
        dest="force_reference",
        default=None,
        choices=["weight", "zero"],
        help="the NMPC's u_d for every gait (default: each gait's own)",
    )
    bg.add_argument("--seconds", type=_episode_seconds, default=10.0)
    bg.add_argument("--json", type=_json_path, default=None)
    bg.add_argument("--quiet", action="store_true")
    _ray_flag(bg)
    bg.set_defaults(func=_bench_gaits)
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
    import importlib

    from .io import disk_full_message

    modules, argv = _imports(sys.argv[1:] if argv is None else list(argv))
    for module in modules:
        try:
            importlib.import_module(module)
        except ImportError as exc:
            print(f"so3loco: error: --import {module}: {exc}", file=sys.stderr)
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
