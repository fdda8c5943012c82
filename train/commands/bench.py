"""``so3loco bench …``: each benchmark's flags and the call that runs it."""

from __future__ import annotations

import argparse

from ..extras import require_extra
from .flags import (
    csv_values,
    episode_seconds,
    int_list,
    json_path,
    positive_int,
    ray_flag,
    seed_value,
)


def _emit(text: str, data, out: str | None) -> int:
    """Print a result and, when asked, write it as JSON (atomically)."""
    from ..io import write_json

    print(text)
    if out:
        write_json(out, data)
        print(f"wrote {out}")
    return 0


def _bench(args) -> int:
    from ..bench import bench_nmpc, format_bench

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
    from ..bench import bench_env, format_bench_env

    result = bench_env(
        args.env_id,
        steps=args.steps,
        seed=args.seed,
        gait=args.gait,
        speed=args.speed,
        repeats=args.repeats,
    )
    return _emit(format_bench_env(result), result, args.json)


def _bench_vec(args) -> int:
    from ..bench_vec import bench_vec, format_bench_vec

    result = bench_vec(
        args.env_id,
        num_envs=int_list("--num-envs", args.num_envs),
        workers=int_list("--workers", args.workers),
        env_steps=args.env_steps,
        repeats=args.repeats,
        speed=args.speed,
        seed=args.seed,
        progress=not args.quiet,
        spin_waits=(None,)
        if args.spin_wait is None
        else csv_values("--spin-wait", args.spin_wait, float, 0.0),
    )
    return _emit(format_bench_vec(result), result, args.json)


def _bench_compiled(args) -> int:
    from ..bench import bench_compiled, format_compiled

    rows = bench_compiled(args.seconds, args.seed, progress=not args.quiet)
    return _emit(format_compiled(rows), rows, args.json)


def _bench_threads(args) -> int:
    from ..bench import bench_threads, format_bench_threads

    result = bench_threads(args.robot, args.seconds, args.seed, progress=not args.quiet)
    return _emit(format_bench_threads(result), result, args.json)


def _bench_controllers(args) -> int:
    from ..bench_controllers import bench_controllers, format_controllers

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
    from ..bench_ray import bench_ray, format_bench_ray

    result = bench_ray(
        args.env_id,
        workers=int_list("--workers", args.workers),
        episodes=args.episodes,
        seconds=args.seconds,
        seed=args.seed,
        cores_per_node=args.cores_per_node,
        progress=not args.quiet,
        repeats=args.repeats,
    )
    return _emit(format_bench_ray(result), result, args.json)


def _bench_weights(args) -> int:
    from ..weights import bench_weights, format_weights

    rows = bench_weights(
        episodes=args.episodes, seconds=args.seconds, progress=not args.quiet, ray=args.ray
    )
    return _emit(format_weights(rows), rows, args.json)


def _bench_terrain(args) -> int:
    from ..bench_terrain import TERRAIN_CASES, bench_terrain, format_terrain

    cases = TERRAIN_CASES
    if args.terrains is not None:
        known = dict(TERRAIN_CASES)
        names = args.terrains.split(",")
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ValueError(f"unknown terrain(s) {unknown}; valid: {list(known)}")
        cases = tuple((n, known[n]) for n in names)
    if args.levels is not None:
        levels = csv_values("--levels", args.levels, int, minimum=0)
        cases = tuple((n, levels) for n, _ in cases)
    rows = bench_terrain(
        args.env_id,
        cases,
        args.episodes,
        args.seconds,
        args.speed,
        progress=not args.quiet,
        ray=args.ray,
    )
    return _emit(format_terrain(rows), rows, args.json)


def _bench_robots(args) -> int:
    from ..bench_robots import bench_robots, format_robots

    rows = bench_robots(
        tuple(args.ids.split(",")),
        episodes=args.episodes,
        seconds=args.seconds,
        seed=args.seed,
        progress=not args.quiet,
    )
    return _emit(format_robots(rows), rows, args.json)


def speed_fractions(text: str) -> tuple[float, ...]:
    """``--speeds``: comma-separated fractions in (0, 1] (argparse names the flag on error)."""
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"not comma-separated numbers: {text!r}") from None
    if not values or any(not 0.0 < v <= 1.0 for v in values):
        raise argparse.ArgumentTypeError(f"each fraction must be in (0, 1], got {text!r}")
    return values


def _bench_gaits(args) -> int:
    from ..gaits_report import bench_gaits, format_gaits

    rows = bench_gaits(
        episodes=args.episodes,
        seconds=args.seconds,
        progress=not args.quiet,
        fidelity=args.fidelity,
        force_reference=args.force_reference,
        ray=args.ray,
        fractions=args.speeds,
    )
    return _emit(format_gaits(rows), rows, args.json)


def _outputs(parser, quiet: bool = True) -> None:
    """``--json`` (also write the result there) and, unless ``quiet`` is False, ``--quiet``."""
    parser.add_argument("--json", type=json_path, default=None)
    if quiet:
        parser.add_argument("--quiet", action="store_true")


def add_commands(sub, fmt: dict) -> None:
    """Add this module's commands to the ``so3loco`` parser's subcommands."""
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
    bn.add_argument("--seconds", type=episode_seconds, default=10.0)
    bn.add_argument("--seed", type=seed_value, default=0)
    bn.add_argument(
        "--controllers",
        default="nmpc",
        help="comma-separated controllers to time on the recorded problems (nmpc,convex_mpc)",
    )
    _outputs(bn)
    bn.set_defaults(func=_bench)
    be = bsub.add_parser("env", help="env steps/s with the NMPC in the loop and with a zero action")
    be.add_argument("env_id")
    be.add_argument("--gait", default=None)
    be.add_argument("--speed", type=float, default=None)
    be.add_argument("--steps", type=positive_int, default=400)
    be.add_argument("--repeats", type=positive_int, default=5)
    be.add_argument("--seed", type=seed_value, default=0)
    _outputs(be, quiet=False)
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
    bv.add_argument("--env-steps", dest="env_steps", type=positive_int, default=4000)
    bv.add_argument("--repeats", type=positive_int, default=3)
    bv.add_argument("--speed", type=float, default=1.0)
    bv.add_argument("--seed", type=seed_value, default=0)
    _outputs(bv)
    bv.set_defaults(func=_bench_vec)
    from ..bench_controllers import TASKS, VARIANTS

    bc = bsub.add_parser(
        "controllers", help="the NMPC beside the Euler-angle convex MPC on every task (Why SO(3))"
    )
    bc.add_argument("--tasks", default=",".join(TASKS), help="comma-separated tasks")
    bc.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated variants")
    bc.add_argument("--episodes", type=positive_int, default=10, help="seeds per task and variant")
    bc.add_argument("--seed", type=seed_value, default=0, help="first seed")
    _outputs(bc)
    bc.set_defaults(func=_bench_controllers)
    bcp = bsub.add_parser(
        "compiled",
        help="the NMPC with DAQP inside its compiled loop beside DAQP called from Python",
    )
    bcp.add_argument(
        "--seconds", type=episode_seconds, default=10.0, help="recorded episode length (s)"
    )
    bcp.add_argument("--seed", type=seed_value, default=0)
    _outputs(bcp)
    bcp.set_defaults(func=_bench_compiled)
    bt = bsub.add_parser(
        "threads", help="NMPC solve time with one BLAS thread inside solves and without"
    )
    bt.add_argument("--robot", default="quintaped")
    bt.add_argument("--seconds", type=episode_seconds, default=5.0)
    bt.add_argument("--seed", type=seed_value, default=0)
    _outputs(bt)
    bt.set_defaults(func=_bench_threads)
    br = bsub.add_parser("ray", help="expert-label throughput with 1, 2, ... local Ray workers")
    br.add_argument("env_id", nargs="?", default="QuadrupedSRB-v0")
    br.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    br.add_argument("--episodes", type=positive_int, default=8)
    br.add_argument("--seconds", type=episode_seconds, default=5.0)
    br.add_argument("--seed", type=seed_value, default=0)
    br.add_argument("--repeats", type=positive_int, default=3, help="timed runs per count")
    br.add_argument(
        "--cores-per-node",
        dest="cores_per_node",
        type=positive_int,
        default=2,
        help="cores per node of the cluster estimate",
    )
    _outputs(br)
    br.set_defaults(func=_bench_ray)
    bw = bsub.add_parser("weights", help="ablation of the force weight and force reference")
    bw.add_argument("--episodes", type=positive_int, default=5)
    bw.add_argument("--seconds", type=episode_seconds, default=10.0)
    _outputs(bw)
    ray_flag(bw)
    bw.set_defaults(func=_bench_weights)
    btr = bsub.add_parser(
        "terrain", help="the NMPC alone on each terrain and level, blind and terrain-aware"
    )
    btr.add_argument("env_id", nargs="?", default="Quadruped-v0")
    btr.add_argument("--terrains", default=None, help="comma list (default: the README's)")
    btr.add_argument("--levels", default=None, help="comma list of levels 0-9 for each terrain")
    btr.add_argument("--episodes", type=positive_int, default=20)
    btr.add_argument("--seconds", type=episode_seconds, default=20.0)
    btr.add_argument("--speed", type=float, default=1.0)
    _outputs(btr)
    ray_flag(btr)
    btr.set_defaults(func=_bench_terrain)
    from ..bench_robots import ROBOT_IDS

    bro = bsub.add_parser("robots", help="the real robots (model files) under the NMPC")
    bro.add_argument("--ids", default=",".join(ROBOT_IDS), help="comma-separated ids")
    bro.add_argument("--episodes", type=positive_int, default=10, help="seeds per row")
    bro.add_argument("--seconds", type=episode_seconds, default=20.0, help="episode length (s)")
    bro.add_argument("--seed", type=seed_value, default=0, help="first seed")
    _outputs(bro)
    bro.set_defaults(func=_bench_robots)
    bg = bsub.add_parser(
        "gaits", help="every gait of every robot at fractions of its top speed, made / commanded"
    )
    bg.add_argument("--episodes", type=positive_int, default=5)
    bg.add_argument(
        "--speeds",
        type=speed_fractions,
        default=(1.0,),
        help="comma-separated fractions of each robot's top v_x, each in (0, 1]",
    )
    bg.add_argument("--fidelity", default="srb", help="srb or articulated")
    bg.add_argument(
        "--force-reference",
        dest="force_reference",
        default=None,
        choices=["weight", "zero"],
        help="the NMPC's u_d for every gait (default: each gait's own)",
    )
    bg.add_argument("--seconds", type=episode_seconds, default=10.0)
    _outputs(bg)
    ray_flag(bg)
    bg.set_defaults(func=_bench_gaits)
