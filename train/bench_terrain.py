"""``so3loco bench terrain``: the expert alone on every terrain and level, blind and aware,
the NMPC beside the convex MPC.

Each row runs the expert (zero residual) for the same seeds at a forward command on one
terrain kind and level, with one of :data:`PLANNER_ROWS`: the NMPC with the planner blind
(``terrain_aware=False``: it plans for the flat floor while the feet meet the relief), the
NMPC aware (footholds settled on the relief, contact frames from its normals, the body's
reference on the ground under the hips), and the convex MPC (Di Carlo et al., its own
defaults) with the same aware planner. Each seed draws its own terrain, the same for every
row. The tracking errors are against the task's reference over the relief, whichever the
planner sees (:meth:`~so3loco.envs.loop.control_loop.ControlLoop.tracking`). The figures: the
fall rate, the mean speed (distance made good over the nominal episode,
:func:`~so3loco.train.rollout.mean_speed`) and the RMSEs of the README's tables.
"""

from __future__ import annotations

from .episodes import run_expert
from .rollout import mean_speed, summarise

__all__ = ["bench_terrain", "format_terrain", "TERRAIN_CASES", "PLANNER_ROWS"]

TERRAIN_CASES = (
    ("rough", (3, 6, 9)),
    ("slopes", (2, 4, 6)),
    ("stairs", (2, 4, 6, 9)),
    ("mixed", (2, 4, 6, 9)),
)
"""The terrains and levels of the README's table."""

PLANNER_ROWS = (("blind", False, "nmpc"), ("aware", True, "nmpc"), ("aware", True, "convex_mpc"))
"""Each level's rows: (the planner's label, whether it sees the terrain, the controller)."""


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
            for label, aware, controller in PLANNER_ROWS:
                kwargs = dict(terrain=terrain, terrain_level=int(level), terrain_aware=aware)
                logs, wall = run_expert(
                    env_id,
                    speed=speed,
                    episodes=episodes,
                    seconds=seconds,
                    seed=seed,
                    progress=progress,
                    env_kwargs=dict(kwargs, controller=controller),
                    ray=ray,
                )
                row = summarise(env_id, None, logs, wall, **kwargs)
                row["planner"] = label
                row["mean_speed"] = mean_speed(logs, seconds)
                row["command_speed"] = speed
                row["seconds"] = seconds
                rows.append(row)
                if progress:
                    print(
                        f"{terrain} {level} {label} {controller}: falls "
                        f"{row['falls']}/{episodes}, speed {row['mean_speed']:.2f} m/s",
                        flush=True,
                    )
    return rows


def format_terrain(rows: list[dict]) -> str:
    """The README's table: blind and aware side by side for each terrain and level (no solve
    times: this benchmark runs beside other work; ``bench nmpc`` times the solver)."""
    head = (
        "| terrain | level | planner | controller | falls | mean speed (m/s) | RMSE v (m/s) "
        "| RMSE R (rad) | RMSE p (m) | iterations |\n|---|---|---|---|---|---|---|---|---|---|"
    )
    lines = [head]
    for r in rows:
        mpc = r["mpc"]
        lines.append(
            f"| {r['terrain']} | {r['terrain_level']} | "
            f"{r['planner']} | {r['controller']} | {r['falls']}/{r['episodes']} | "
            f"{r['mean_speed']:.2f} | {r['rmse_velocity']:.3f} | {r['rmse_orientation']:.3f} | "
            f"{r['rmse_position']:.3f} | {mpc['iterations_mean']:.2f} |"
        )
    return "\n".join(lines)
