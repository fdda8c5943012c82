"""``so3loco bench robots``: the real robots (from their model files) under the NMPC.

Each row runs the expert (the env's NMPC, zero residual) on one id at one command for the
same seeds: the trot at 0.25, 0.5 and 1.0 m/s and a turn (0.5 m/s, 0.5 rad/s), the walk at
0.25 and 0.5 m/s, with random 3-D pushes of up to 10 % of the robot's weight, on flat
ground; then each terrain of :data:`TERRAIN_CASES` at 0.5 m/s with the terrain-aware
planner, no pushes, twice the seeds.
The figures: falls, the mean speed (distance made good along the command over the nominal
episode), the RMSEs, the solve time. The articulated ids (``Go1-v0``, ``Spot-v0``) are the
robots' own model files; the SRB ids their single rigid bodies.
"""

from __future__ import annotations

import gymnasium as gym

from .episodes import run_expert
from .rollout import mean_speed, resolve_env_id, summarise

__all__ = ["bench_robots", "format_robots", "ROBOT_CASES", "ROBOT_IDS", "TERRAIN_CASES"]

ROBOT_IDS = ("Go1-v0", "Go1SRB-v0", "Spot-v0", "SpotSRB-v0")
"""The real robots' ids the benchmark runs."""
ROBOT_CASES = (
    ("trot", 0.25, 0.0), ("trot", 0.5, 0.0), ("trot", 1.0, 0.0), ("trot", 0.5, 0.5),
    ("walk", 0.25, 0.0), ("walk", 0.5, 0.0),
)  # fmt: skip
"""(gait, v_x m/s, yaw rate rad/s) of each flat-ground row."""
TERRAIN_CASES = (("rough", 3), ("slopes", 3), ("stairs", 2))
"""(terrain, level) of each terrain row (0.5 m/s, the terrain-aware planner)."""
TERRAIN_SPEED = 0.5


def bench_robots(
    ids=ROBOT_IDS, cases=ROBOT_CASES, episodes: int = 10, seconds: float = 20.0,
    push_fraction: float = 0.1, seed: int = 0, progress: bool = True,
    terrains=TERRAIN_CASES,
) -> list[dict]:  # fmt: skip
    """One row per (id, command) and per (id, terrain); see the module docstring."""
    rows = []
    for env_id in ids:
        env_id = resolve_env_id(env_id)
        robot = gym.make(env_id).unwrapped.robot
        push = push_fraction * robot.mass * 9.81
        runs = [((gait, speed, yaw_rate), push, episodes, {}) for gait, speed, yaw_rate in cases]
        runs += [
            (("trot", TERRAIN_SPEED, 0.0), 0.0, 2 * episodes,
             dict(terrain=name, terrain_level=level, terrain_aware=True))
            for name, level in terrains
        ]  # fmt: skip
        for (gait, speed, yaw_rate), push_n, n, extra in runs:
            kwargs = dict(command=(speed, 0.0, yaw_rate), **extra)
            logs, wall = run_expert(
                env_id, gait=gait, speed=None, push=push_n or None, episodes=n,
                seconds=seconds, seed=seed, progress=progress, env_kwargs=kwargs,
            )  # fmt: skip
            row = summarise(env_id, gait, logs, wall)
            row.update(speed=speed, yaw_rate=yaw_rate, push_max_n=push_n, seconds=seconds,
                       mean_speed=mean_speed(logs, seconds), mass=robot.mass,
                       terrain=extra.get("terrain", "flat"),
                       terrain_level=extra.get("terrain_level", 0))  # fmt: skip
            rows.append(row)
            if progress:
                print(f"{env_id} {row['terrain']} {gait} {speed} m/s {yaw_rate} rad/s: falls "
                      f"{row['falls']}/{n}", flush=True)  # fmt: skip
    return rows


def format_robots(rows: list[dict]) -> str:
    lines = [
        "| id | ground | gait | command v_x (m/s), yaw rate (rad/s) | pushes up to (N) | falls "
        "| mean speed (m/s) | RMSE v (m/s) | RMSE R (rad) | RMSE p (m) | solve p50 / p99 (ms) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        mpc = r["mpc"]
        ground = r.get("terrain", "flat")
        # distance made good along the start's heading: on a turn's circle it says nothing
        speed = "—" if r["yaw_rate"] else f"{r['mean_speed']:.2f}"
        if ground != "flat":
            ground = f"{ground} {r['terrain_level']}"
        lines.append(
            f"| {r['env_id'].split('/')[-1]} | {ground} | {r['gait']} | {r['speed']}, "
            f"{r['yaw_rate']} | "
            f"{r['push_max_n']:.0f} | {r['falls']}/{r['episodes']} | {speed} | "
            f"{r['rmse_velocity']:.3f} | {r['rmse_orientation']:.3f} | {r['rmse_position']:.3f} "
            f"| {mpc['solve_ms_p50']:.2f} / {mpc['solve_ms_p99']:.2f} |"
        )
    return "\n".join(lines)
