"""``so3loco rollout`` (expert rollouts, their metrics, videos and datasets) and
``so3loco paper-fig3``."""

from __future__ import annotations

from pathlib import Path

from so3loco.envs.env_config import add_flag

from ..extras import require_extra
from .flags import (
    controller_flag,
    dataset_id,
    episode_seconds,
    out_path,
    positive_int,
    ray_flag,
    seed_value,
    terrain_flags,
    terrain_kwargs,
)


def _rollout(args) -> int:
    from ..episodes import run_expert
    from ..io import atomic_write, write_json
    from ..rollout import format_table, mean_speed, resolve_env_id, summarise
    from ..rundir import claim

    env_id = resolve_env_id(args.env_id)
    env_kwargs = dict(foothold_hip=args.foothold_hip, controller=args.controller)
    env_kwargs.update(terrain_kwargs(args))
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
            from ..dataset import record_dataset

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

        made = gym.make(env_id, foothold_hip=args.foothold_hip).unwrapped
        gait = args.gait or made.gait.name
        metrics = summarise(
            env_id,
            gait,
            logs,
            wall,
            speed=args.speed,
            push_max_n=args.push,
            seconds=args.seconds,
            foothold_hip=made.loop.foothold_hip,  # the env's own where the flag left it unset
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


def _fig3(args) -> int:
    from ..fig3 import paper_fig3
    from ..rollout import format_table
    from ..rundir import claim

    with claim(args.out, ("fig3.png", "fig3.json"), overwrite=args.overwrite):
        metrics = paper_fig3(
            args.out, env_id=args.env, seconds=args.seconds, seed=args.seed, progress=not args.quiet
        )
    print(format_table(metrics))
    print(f"wrote {Path(args.out) / 'fig3.png'} and {Path(args.out) / 'fig3.json'}")
    return 0


def add_commands(sub, fmt: dict) -> None:
    """Add this module's commands to the ``so3loco`` parser's subcommands."""
    r = sub.add_parser("rollout", help="run the expert controller and write metrics.json", **fmt)
    r.add_argument("env_id", help="an id, with or without 'so3loco/'")
    r.add_argument("--gait", default=None, help="a gait; unset: the robot's default")
    r.add_argument("--speed", type=float, default=None, help="forward speed command v_x (m/s)")
    r.add_argument("--vy", type=float, default=0.0, help="lateral speed command (m/s)")
    r.add_argument("--yaw-rate", dest="yaw_rate", type=float, default=0.0, help="yaw rate (rad/s)")
    r.add_argument("--push", type=float, default=None, help="max push force (N); off if unset")
    r.add_argument("--episodes", type=positive_int, default=1, help="seeded episodes")
    r.add_argument("--seconds", type=episode_seconds, default=10.0, help="episode length (s)")
    r.add_argument("--seed", type=seed_value, default=0, help="first seed")
    r.add_argument(
        "--out", type=out_path, default="runs/rollout", help="folder for metrics.json (and the GIF)"
    )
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
        type=dataset_id,
        default=None,
        help="also record a Minari dataset of this id (namespace/name-vN)",
    )
    r.add_argument(
        "--overwrite", action="store_true", help="replace the results in --out (and the dataset)"
    )
    ray_flag(r)
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    add_flag(r, "foothold_hip")
    controller_flag(r)
    terrain_flags(r)
    r.set_defaults(func=_rollout)

    f = sub.add_parser("paper-fig3", help="reproduce the paper's Fig. 3", **fmt)
    f.add_argument(
        "--out", type=out_path, default="results/fig3", help="folder for fig3.png and fig3.json"
    )
    f.add_argument("--env", default="so3loco/QuadrupedSRB-v0", help="the env id")
    f.add_argument("--seconds", type=episode_seconds, default=10.0, help="episode length (s)")
    f.add_argument("--seed", type=seed_value, default=0, help="the episode's seed")
    f.add_argument("--quiet", action="store_true", help="no progress bar")
    f.add_argument("--overwrite", action="store_true", help="replace the results in --out")
    f.set_defaults(func=_fig3)
