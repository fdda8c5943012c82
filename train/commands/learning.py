"""``so3loco train bc|dagger|residual``, ``eval`` and ``sweep``: each parser with its own flags."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from so3loco.envs import ACTION_MODES

from ..extras import require_extra
from .flags import (
    controller_flag,
    csv_values,
    dataset_id,
    env_kwargs_of,
    episode_seconds,
    json_path,
    layer_sizes,
    out_path,
    positive_int,
    ray_flag,
    seed_value,
    task_flags,
)


def _run_task(policy: str) -> dict:
    """The task a policy was trained on: the ``config`` of the ``train.json`` of its run
    folder (the folder itself, or the one a ``student.zip`` is in); empty when there is none."""
    from ..imports import import_modules
    from ..io import read_json

    folder = Path(policy)
    folder = folder if folder.is_dir() else folder.parent
    meta = folder / "train.json"
    exported = folder / "policy.json"
    if meta.is_file():
        config = read_json(meta, "the run's train.json").get("config", {})
    elif exported.is_file():  # so3loco export: the task it records
        spec = read_json(exported, "the exported policy's policy.json")
        config = {**spec.get("task", {}), **{k: spec.get(k) for k in ("env_id", "gait")}}
        config.update(env_kwargs=spec.get("env_kwargs", []), imports=spec.get("imports", []))
        meta = exported
    else:
        return {}
    config = _checked_task(config, meta)
    imports = config.get("imports", [])
    if not isinstance(imports, list) or not all(isinstance(m, str) for m in imports):
        raise ValueError(
            f"{str(meta)!r}: config.imports must be a list of module names, got {imports!r}"
        )
    import_modules(imports)  # the robots the run's id needs, as its training had them
    return config


_TASK_TYPES = {
    "env_id": str,
    "gait": str,
    "speed": (int, float),
    "push": (int, float),
    "seconds": (int, float),
}


def _checked_task(config, meta: Path) -> dict:
    """A run's task from its train.json's ``config``, each field of its type (None allowed)
    and ``env_kwargs`` a list of ``[name, value]`` pairs: ``ValueError`` naming the file and
    the field otherwise (an edited ``"gait": 7`` was a TypeError traceback)."""
    where = f"{str(meta)!r}"
    if not isinstance(config, dict):
        raise ValueError(f"{where}: config must be an object, got {type(config).__name__}")
    for key, kind in _TASK_TYPES.items():
        value = config.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, kind)):
            raise ValueError(f"{where}: config.{key} is {value!r}, not a {_kind_name(kind)}")
    pairs = config.get("env_kwargs", [])
    if not isinstance(pairs, list) or not all(
        isinstance(p, list) and len(p) == 2 and isinstance(p[0], str) for p in pairs
    ):
        raise ValueError(
            f"{where}: config.env_kwargs must be a list of [name, value] pairs, got {pairs!r}"
        )
    return dict(config)


def _kind_name(kind) -> str:
    return "string" if kind is str else "number"


def _defaults(config_cls) -> dict:
    """A training config's defaults by field: the flags of its command take theirs from
    here, so a default is written once (in the config)."""
    import dataclasses

    return {f.name: f.default for f in dataclasses.fields(config_cls)}


def _default_speed(env_id: str) -> float:
    """The forward speed a task runs at when none is given: the top of the id's v_x range."""
    import gymnasium as gym

    from ..rollout import resolve_env_id

    env = gym.make(resolve_env_id(env_id))
    return float(env.unwrapped.command_ranges[0][1])


def _train(args) -> int:
    """``train bc|dagger|residual``: each parser has its own flags (:func:`add_commands`)."""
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
        args.speed = _default_speed(args.env_id)
        print(f"speed: {args.speed} m/s (the top of {args.env_id}'s v_x range; --speed to choose)")
    if args.algo in ("bc", "dagger"):
        from ..dagger import DaggerConfig, train_dagger

        if dataset:
            from ..dagger import train_bc_from_dataset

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
        from ..residual import ResidualConfig, train_residual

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


def _export(args) -> int:
    require_extra("train", "so3loco export (reading a trained policy)")
    require_extra("deploy", "so3loco export (writing and checking ONNX)")
    from ..export import export_run

    _run_task(args.run)  # the robots its id needs (the run's --import modules)
    out = export_run(args.run, args.out, overwrite=args.overwrite)
    print(f"wrote {out}/policy.onnx and {out}/policy.json")
    return 0


def _eval(args) -> int:
    require_extra("train", "so3loco eval (loading a trained policy)")
    from ..evaluate import evaluate
    from ..io import write_json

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
        task["speed"] = _default_speed(env_id)
    env_kwargs = (
        {}
        if args.env_id and args.env_id != run.get("env_id")
        else dict((k, tuple(v) if isinstance(v, list) else v) for k, v in run.get("env_kwargs", []))
    )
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
    cost = (
        f"speed-up per action {r['speedup_per_action']:.3g}x"
        if not p["ms_nmpc_in_step"]
        else f"per action the policy {p['ms_policy']:.3g} ms + the NMPC solved in env.step "
        f"{p['ms_nmpc_in_step']:.3g} ms: {1 / r['speedup_per_action']:.3g}x the NMPC "
        "alone"
    )
    print(f"return fraction {r['return_fraction']:.3f}, {cost}")
    if args.json:
        write_json(args.json, r)
        print(f"wrote {args.json}")
    return 0


def _sweep(args) -> int:
    from ..sweep import SweepConfig, format_sweep, sweep

    masses = csv_values("--mass-scales", args.mass_scales, float)
    scales = csv_values("--residual-scales", args.residual_scales, float)
    for flag, values in (("--mass-scales", masses), ("--residual-scales", scales)):
        if min(values) <= 0.0 or not all(math.isfinite(v) for v in values):
            raise ValueError(
                f"{flag} must be comma-separated finite numbers > 0, got "
                f"{','.join(map(str, values))!r}"
            )
    masses = tuple(None if m == 1.0 else m for m in masses)
    seeds = csv_values("--seeds", args.seeds, int, 0)
    cfg = SweepConfig(
        env_id=args.env_id,
        algos=tuple(args.algos.split(",")),
        residual_scales=scales,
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


def add_commands(sub, fmt: dict) -> None:
    """Add this module's commands to the ``so3loco`` parser's subcommands."""
    from ..dagger import DaggerConfig
    from ..residual import ALGOS, ResidualConfig

    t = sub.add_parser("train", help="train bc | dagger | residual", **fmt)
    tsub = t.add_subparsers(dest="algo", required=True, metavar="{bc,dagger,residual}")
    student, rl = _defaults(DaggerConfig), _defaults(ResidualConfig)  # the flags' defaults

    def trainer(name: str, help: str, defaults: dict) -> argparse.ArgumentParser:
        """``train NAME``: the flags every training run has."""
        q = tsub.add_parser(name, help=help, **fmt)
        q.add_argument("env_id", help="an id, with or without 'so3loco/'")
        task_flags(q, seconds=defaults["seconds"])
        q.add_argument("--seed", type=seed_value, default=defaults["seed"], help="training seed")
        out = "runs/bc" if name == "bc" else defaults["out"]
        q.add_argument("--out", type=out_path, default=out, help="run folder")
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
        q.add_argument(
            "--episodes",
            type=positive_int,
            default=student["episodes_per_round"],
            help="expert episodes (per round for dagger)",
        )
        q.add_argument(
            "--epochs",
            type=positive_int,
            default=student["epochs"],
            help="student epochs per round",
        )
        q.add_argument(
            "--net-arch",
            dest="net_arch",
            type=layer_sizes,
            default=student["net_arch"],
            help="student hidden sizes",
        )
        ray_flag(q)

    bc = trainer("bc", "a student cloned from the expert's rollouts or a Minari dataset", student)
    bc.add_argument(
        "--dataset",
        type=dataset_id,
        default=None,
        help="a Minari dataset (its id) instead of rollouts",
    )
    student_flags(bc)
    dg = trainer("dagger", "a student trained by DAgger, the expert labelling its states", student)
    resume_flag(dg)
    dg.add_argument("--rounds", type=positive_int, default=student["rounds"], help="dagger rounds")
    student_flags(dg)
    rs = trainer("residual", "an RL policy (PPO or SAC) on top of the controller", rl)
    resume_flag(rs)
    rs.add_argument(
        "--rl-algo",
        dest="rl_algo",
        default=rl["algo"],
        choices=list(ALGOS),
        help="the RL algorithm",
    )
    rs.add_argument(
        "--action-mode",
        dest="action_mode",
        default=rl["action_mode"],
        choices=list(ACTION_MODES),
        help="residual on the controller, all forces from scratch, joint targets from "
        "scratch or joint torques on the leg controller (articulated ids)",
    )
    rs.add_argument("--timesteps", type=positive_int, default=rl["timesteps"], help="RL env steps")
    rs.add_argument(
        "--n-envs", dest="n_envs", type=positive_int, default=rl["n_envs"], help="parallel envs"
    )
    rs.add_argument(
        "--workers",
        type=positive_int,
        default=rl["workers"],
        help="processes the envs are stepped in (default one per core, at most n-envs)",
    )
    rs.add_argument(
        "--torch-threads",
        dest="torch_threads",
        type=positive_int,
        default=rl["torch_threads"],
        help="torch's threads (default: the cores the env processes leave, at least 1)",
    )
    rs.add_argument(
        "--ppo-rollout",
        dest="ppo_rollout",
        type=positive_int,
        default=rl["ppo_rollout"],
        help="PPO: env steps per update over all envs (each env takes ceil(rollout / "
        "n-envs)); the same updates whatever --n-envs",
    )
    rs.add_argument(
        "--checkpoint-every",
        dest="checkpoint_every",
        type=positive_int,
        default=rl["checkpoint_every"],
        help="env steps between checkpoints (what --resume starts from)",
    )

    ex = sub.add_parser(
        "export", help="a trained run as policy.onnx and policy.json (run by onnxruntime)", **fmt
    )
    ex.add_argument(
        "run", help="a train bc|dagger folder (or its student.zip) or a train residual folder"
    )
    ex.add_argument("--out", type=out_path, required=True, help="the folder to write")
    ex.add_argument("--overwrite", action="store_true", help="replace an --out that exists")
    ex.set_defaults(func=_export)

    ev = sub.add_parser("eval", help="evaluate a policy beside the expert on the same seeds", **fmt)
    ev.add_argument("policy", help="a student.zip, a train residual run folder or an export")
    ev.add_argument(
        "env_id",
        nargs="?",
        default=None,
        help="an id, with or without 'so3loco/'; unset: the run's (its train.json)",
    )
    ev.add_argument("--episodes", type=positive_int, default=10, help="seeded episodes")
    ev.add_argument("--seed", type=seed_value, default=10_000, help="first seed")
    task_flags(ev, from_run=True)
    ev.add_argument("--json", type=json_path, default=None, help="also write the result as JSON")
    ev.add_argument("--quiet", action="store_true", help="no progress bar")
    controller_flag(ev)
    ray_flag(ev)
    ev.set_defaults(func=_eval)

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
    sw.add_argument("--timesteps", type=positive_int, default=100_000)
    sw.add_argument("--n-envs", dest="n_envs", type=positive_int, default=2)
    sw.add_argument("--speed", type=float, default=1.0)
    sw.add_argument("--push", type=float, default=None)
    sw.add_argument("--seconds", type=episode_seconds, default=10.0)
    sw.add_argument("--eval-episodes", dest="eval_episodes", type=positive_int, default=10)
    sw.add_argument("--cpus-per-trial", dest="cpus_per_trial", type=positive_int, default=1)
    sw.add_argument("--out", type=out_path, default="runs/sweep")
    sw.add_argument("--overwrite", action="store_true")
    sw.add_argument("--quiet", action="store_true")
    ray_flag(sw)
    sw.set_defaults(func=_sweep)
