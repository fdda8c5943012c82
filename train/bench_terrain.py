"""``so3loco bench terrain``: the NMPC alone on every terrain and level, blind and aware.

Each row runs the expert (the env's NMPC, zero residual) for the same seeds at a forward
command on one terrain kind and level, once with the planner blind (``terrain_aware=False``:
it plans for the flat floor while the feet meet the relief) and once aware (footholds on the
relief, contact frames from its normals, the COM reference riding it). Each seed draws its
own terrain, the same for both planners. The figures: the fall rate, the mean speed (distance
made good over the nominal episode, :func:`~so3loco.train.rollout.mean_speed`) and the
RMSEs of the README's tables.
"""

from __future__ import annotations

from .episodes import run_expert
from .rollout import mean_speed, summarise

__all__ = ["bench_terrain", "format_terrain", "TERRAIN_CASES"]

TERRAIN_CASES = (("rough", (3, 6, 9)), ("slopes", (2, 4, 6)), ("stairs", (2, 4, 6)),
                 ("mixed", (2, 4, 6)))  # fmt: skip
"""The terrains and levels of the README's table."""


def bench_terrain(
    env_id: str = "Quadruped-v0",
    cases=TERRAIN_CASES,
    episodes: int = 20,
    seconds: float = 20.0,
    speed: float = 1.0,
    seed: int = 0,
    progress: bool = True,
    ray: str | None = None,
) -> list[dict]:
    """One row per (terrain, level, planner); see the module docstring."""
    rows = []
    for terrain, levels in cases:
        for level in levels:
            for aware in (False, True):
                kwargs = dict(terrain=terrain, terrain_level=int(level), terrain_aware=aware)
                logs, wall = run_expert(
                    env_id, speed=speed, episodes=episodes, seconds=seconds, seed=seed,
                    progress=progress, env_kwargs=kwargs, ray=ray,
                )  # fmt: skip
                row = summarise(env_id, None, logs, wall, **kwargs)
                row["mean_speed"] = mean_speed(logs, seconds)
                row["command_speed"] = speed
                row["seconds"] = seconds
                rows.append(row)
                if progress:
                    print(
                        f"{terrain} {level} {'aware' if aware else 'blind'}: "
                        f"falls {row['falls']}/{episodes}, speed {row['mean_speed']:.2f} m/s",
                        flush=True,
                    )
    return rows


def format_terrain(rows: list[dict]) -> str:
    """The README's table: blind and aware side by side for each terrain and level (no solve
    times: this benchmark runs beside other work; ``bench nmpc`` times the solver)."""
    head = (
        "| terrain | level | planner | falls | mean speed (m/s) | RMSE v (m/s) | RMSE R (rad) "
        "| RMSE p (m) | GN iterations |\n|---|---|---|---|---|---|---|---|---|"
    )
    lines = [head]
    for r in rows:
        mpc = r["mpc"]
        lines.append(
            f"| {r['terrain']} | {r['terrain_level']} | "
            f"{'aware' if r['terrain_aware'] else 'blind'} | {r['falls']}/{r['episodes']} | "
            f"{r['mean_speed']:.2f} | {r['rmse_velocity']:.3f} | {r['rmse_orientation']:.3f} | "
            f"{r['rmse_position']:.3f} | {mpc['iterations_mean']:.2f} |"
        )
    return "\n".join(lines)
