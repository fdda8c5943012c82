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

from so3loco.controller import gaits_for

from .episodes import run_expert
from .rollout import mean_speed, resolve_env_id, summarise

__all__ = [
    "bench_robots",
    "format_robots",
    "robots_headline",
    "ROBOT_CASES",
    "ROBOT_IDS",
    "TERRAIN_CASES",
]

ROBOT_IDS = ("Go1-v0", "Go1SRB-v0", "Spot-v0", "SpotSRB-v0")
"""The real robots' ids the benchmark runs."""
ROBOT_CASES = (
    ("trot", 0.25, 0.0),
    ("trot", 0.5, 0.0),
    ("trot", 1.0, 0.0),
    ("trot", 0.5, 0.5),
    ("walk", 0.25, 0.0),
    ("walk", 0.5, 0.0),
)
"""(gait, v_x m/s, yaw rate rad/s) of each flat-ground row."""
TERRAIN_CASES = (("rough", 3), ("slopes", 3), ("stairs", 2))
"""(terrain, level) of each terrain row (0.5 m/s, the terrain-aware planner)."""
TERRAIN_SPEED = 0.5


def own_cases(env) -> tuple[tuple, tuple]:
    """The flat rows and the terrains' (gait, speed) of an id that is not a shipped robot's,
    from its own gaits and command ranges: every walking gait at 0.25, 0.5 and 1.0 × the top
    of its v_x range, its default gait in a turn at half that speed (at half its largest yaw
    rate, where it has one), and its default gait at half the top speed on the terrains."""
    (_, top), _, (_, yaw_top) = env.command_ranges
    walking = [name for name, g in gaits_for(env.robot.name).items() if g.t_swing > 0]
    cases = [(name, round(f * top, 3), 0.0) for name in walking for f in (0.25, 0.5, 1.0)]
    default = env.gait.name
    if yaw_top > 0:
        cases.append((default, round(0.5 * top, 3), round(0.5 * yaw_top, 3)))
    return tuple(cases), (default, round(0.5 * top, 3))


def bench_robots(
    ids=ROBOT_IDS,
    cases=ROBOT_CASES,
    episodes: int = 10,
    seconds: float = 20.0,
    push_fraction: float = 0.1,
    seed: int = 0,
    progress: bool = True,
    terrains=TERRAIN_CASES,
) -> list[dict]:
    """One row per (id, command) and per (id, terrain); see the module docstring. An id
    that is not one of :data:`ROBOT_IDS` (a user's robot) runs its own gaits and speeds
    (:func:`own_cases`) in place of ``cases``."""
    rows = []
    for env_id in ids:
        env_id = resolve_env_id(env_id)
        env = gym.make(env_id).unwrapped
        robot = env.robot
        push = push_fraction * robot.mass * 9.81
        own, (terrain_gait, terrain_speed) = (
            (cases, ("trot", TERRAIN_SPEED))
            if env_id.split("/")[-1] in ROBOT_IDS
            else own_cases(env)
        )
        runs = [((gait, speed, yaw_rate), push, episodes, {}) for gait, speed, yaw_rate in own]
        runs += [
            (
                (terrain_gait, terrain_speed, 0.0),
                0.0,
                2 * episodes,
                dict(terrain=name, terrain_level=level, terrain_aware=True),
            )
            for name, level in terrains
        ]
        for (gait, speed, yaw_rate), push_n, n, extra in runs:
            kwargs = dict(command=(speed, 0.0, yaw_rate), **extra)
            logs, wall = run_expert(
                env_id,
                gait=gait,
                speed=None,
                push=push_n or None,
                episodes=n,
                seconds=seconds,
                seed=seed,
                progress=progress,
                env_kwargs=kwargs,
            )
            row = summarise(env_id, gait, logs, wall)
            row.update(
                speed=speed,
                yaw_rate=yaw_rate,
                push_max_n=push_n,
                seconds=seconds,
                mean_speed=mean_speed(logs, seconds),
                mass=robot.mass,
                terrain=extra.get("terrain", "flat"),
                terrain_level=extra.get("terrain_level", 0),
            )
            rows.append(row)
            if progress:
                print(
                    f"{env_id} {row['terrain']} {gait} {speed} m/s {yaw_rate} rad/s: falls "
                    f"{row['falls']}/{n}",
                    flush=True,
                )
    return rows


def format_robots(rows: list[dict]) -> str:
    lines = [
        "| id | ground | gait | command v_x (m/s), yaw rate (rad/s) | pushes up to (N) | falls "
        "| mean speed (m/s) | made / commanded | RMSE v (m/s) | RMSE R (rad) | RMSE p (m) "
        "| solve p50 / p99 (ms) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        mpc = r["mpc"]
        ground = r.get("terrain", "flat")
        # distance made good along the start's heading (signed): on a turn's circle it says
        # nothing
        turning = r["yaw_rate"] or not r["speed"]
        speed = "—" if r["yaw_rate"] else f"{r['mean_speed']:+.2f}"
        speed += " | —" if turning else f" | {r['mean_speed'] / r['speed']:+.2f}"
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


def robots_headline(rows: list[dict]) -> str:
    """The README's headline per id: the flat rows' falls and worst velocity RMSE, each
    terrain's falls, and the solve time of the trot at 1.0 m/s."""
    terrains = [(t, lvl) for t, lvl in TERRAIN_CASES]
    head = ", ".join(f"{t} {lvl}" for t, lvl in terrains)
    lines = [
        "| id | flat: falls, worst RMSE v (m/s) over the trot at 0.25 / 0.5 / 1.0 m/s, a turn, "
        f"the walk at 0.25 / 0.5 m/s | {head}: falls | solve p50 / p99 (ms), trot 1.0 m/s |",
        "|---|---|---|---|",
    ]
    for env_id in dict.fromkeys(r["env_id"] for r in rows):
        own = [r for r in rows if r["env_id"] == env_id]
        flat = [r for r in own if r.get("terrain", "flat") == "flat"]
        falls = sum(r["falls"] for r in flat)
        worst = max(r["rmse_velocity"] for r in flat)
        ground = []
        for t, lvl in terrains:
            row = next(r for r in own if r.get("terrain") == t and r["terrain_level"] == lvl)
            ground.append(f"{row['falls']}/{row['episodes']}")
        trot = next(
            r for r in flat if r["gait"] == "trot" and r["speed"] == 1.0 and not r["yaw_rate"]
        )
        mpc = trot["mpc"]
        lines.append(
            f"| {env_id.split('/')[-1]} | {falls}/{sum(r['episodes'] for r in flat)}, {worst:.3f} "
            f"| {', '.join(ground)} | {mpc['solve_ms_p50']:.2f} / {mpc['solve_ms_p99']:.2f} |"
        )
    return "\n".join(lines)
