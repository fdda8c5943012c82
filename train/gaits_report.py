"""Every gait of every SRB robot at the top of its documented speed range (``bench gaits``)."""

from __future__ import annotations

from so3loco.controller import GROUND, WALL, default_settings, gaits_for
from so3loco.envs import DEFAULT_RANGES

from .episodes import run_expert
from .rollout import mean_speed, summarise

__all__ = ["GAIT_CASES", "bench_gaits", "format_gaits"]

ARTICULATED_CASES = (
    ("Monopod-v0", "monopod", False),
    ("Biped-v0", "biped", False),
    ("Tripod-v0", "tripod", False),
    ("Quadruped-v0", "quadruped", False),
    ("Quintaped-v0", "quintaped", False),
    ("QuadrupedWall-v0", "quadruped", True),
)

GAIT_CASES = (
    ("MonopodSRB-v0", "monopod", False),
    ("BipedSRB-v0", "biped", False),
    ("TripodSRB-v0", "tripod", False),
    ("QuadrupedSRB-v0", "quadruped", False),
    ("QuintapedSRB-v0", "quintaped", False),
    ("QuadrupedWallSRB-v0", "quadruped", True),
)


def bench_gaits(
    episodes: int = 5,
    seconds: float = 10.0,
    progress: bool = True,
    fidelity: str = "srb",
    force_reference: str | None = None,
    ray: str | None = None,
) -> list[dict]:
    """One row per (env, gait): metrics of ``episodes`` NMPC rollouts at the top speed.

    ``force_reference`` ("weight" or "zero") overrides the NMPC's u_d for every gait; None
    keeps each gait's default. ``ray``: the episodes as Ray tasks (``run_expert``).
    """
    if fidelity not in ("srb", "articulated"):
        raise ValueError(f"unknown fidelity {fidelity!r}; valid: ['articulated', 'srb']")
    if force_reference not in (None, "weight", "zero"):
        raise ValueError(f"unknown force_reference {force_reference!r}; valid: ['weight', 'zero']")
    rows = []
    for env_id, robot, wall in GAIT_CASES if fidelity == "srb" else ARTICULATED_CASES:
        for name, gait in gaits_for(robot, wall).items():
            key = f"{robot}_wall" if wall else robot
            speed = 0.0 if gait.t_swing == 0 else DEFAULT_RANGES[key][0][1]
            env_kwargs = {}
            if force_reference is not None:
                surface = WALL if wall else GROUND
                env_kwargs["controller_config"] = default_settings(
                    "nmpc", surface, gait, force_reference=force_reference
                )
            logs, wall_s = run_expert(
                env_id,
                gait=name,
                speed=speed,
                episodes=episodes,
                seconds=seconds,
                progress=progress,
                env_kwargs=env_kwargs,
                ray=ray,
            )
            m = summarise(env_id, name, logs, wall_s, speed=speed)
            m["force_reference"] = force_reference or "default"
            m["mean_speed"] = mean_speed(logs, seconds)
            rows.append(m)
    return rows


def format_gaits(rows: list[dict]) -> str:
    lines = [
        "| env | gait | speed (m/s) | falls | mean speed | RMSE v (m/s) | RMSE R (rad) "
        "| RMSE p (m) | solve p50 / p99 (ms) | GN iters |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for m in rows:
        lines.append(
            f"| {m['env_id'].split('/')[-1]} | {m['gait']} | {m['speed']:.1f} | "
            f"{m['falls']}/{m['episodes']} | {m['mean_speed']:.2f} | {m['rmse_velocity']:.3f} | "
            f"{m['rmse_orientation']:.3f} | {m['rmse_position']:.3f} | "
            f"{m['mpc']['solve_ms_p50']:.2f} / {m['mpc']['solve_ms_p99']:.2f} | "
            f"{m['mpc']['iterations_mean']:.2f} |"
        )
    return "\n".join(lines)
