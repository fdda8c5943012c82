"""Every gait of every robot at fractions of the top of its documented speed range
(``bench gaits``), with the signed speed it made over the one it was commanded."""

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


TRACKING_TOLERANCE = 0.15
"""A gait tracks when its signed mean speed is within this fraction of the command."""


def made_over_commanded(mean_speed: float, speed: float) -> float | None:
    """The signed ratio of the speed made good to the command (None for a standing gait):
    1 is on the command; below 0 the robot went the wrong way."""
    return None if speed == 0 else mean_speed / speed


def bench_gaits(
    episodes: int = 5,
    seconds: float = 10.0,
    progress: bool = True,
    fidelity: str = "srb",
    force_reference: str | None = None,
    ray: str | None = None,
    fractions: tuple[float, ...] = (1.0,),
) -> list[dict]:
    """One row per (env, gait, speed): metrics of ``episodes`` NMPC rollouts at each
    fraction of ``fractions`` of the top of the robot's v_x range (a standing gait at 0 once),
    with ``made_over_commanded`` (:func:`made_over_commanded`) and ``tracks`` (no fall, that
    ratio within :data:`TRACKING_TOLERANCE` of 1).

    ``force_reference`` ("weight" or "zero") overrides the NMPC's u_d for every gait; None
    keeps each gait's default. ``ray``: the episodes as Ray tasks (``run_expert``).
    """
    fractions = tuple(float(f) for f in fractions)
    if not fractions or any(not 0.0 < f <= 1.0 for f in fractions):
        raise ValueError(f"speed fractions must be in (0, 1], got {list(fractions)}")
    if fidelity not in ("srb", "articulated"):
        raise ValueError(f"unknown fidelity {fidelity!r}; valid: ['articulated', 'srb']")
    if force_reference not in (None, "weight", "zero"):
        raise ValueError(f"unknown force_reference {force_reference!r}; valid: ['weight', 'zero']")
    rows = []
    for env_id, robot, wall in GAIT_CASES if fidelity == "srb" else ARTICULATED_CASES:
        for name, gait in gaits_for(robot, wall).items():
            key = f"{robot}_wall" if wall else robot
            top = DEFAULT_RANGES[key][0][1]
            for speed in (0.0,) if gait.t_swing == 0 else (f * top for f in fractions):
                rows.append(
                    _gait_row(
                        env_id,
                        name,
                        gait,
                        speed,
                        wall,
                        episodes,
                        seconds,
                        progress,
                        force_reference,
                        ray,
                    )
                )
    return rows


def _gait_row(
    env_id, name, gait, speed, wall, episodes, seconds, progress, force_reference, ray
) -> dict:
    """The metrics of one (env, gait, speed) of :func:`bench_gaits`."""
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
    m["made_over_commanded"] = made_over_commanded(m["mean_speed"], speed)
    ratios = [made_over_commanded(lg.travel / seconds, speed) for lg in logs]
    m["made_over_commanded_range"] = None if speed == 0 else [min(ratios), max(ratios)]
    m["tracks"] = m["falls"] == 0 and (
        speed == 0 or all(abs(r - 1.0) <= TRACKING_TOLERANCE for r in ratios)
    )
    return m


def format_gaits(rows: list[dict]) -> str:
    """The rows as a markdown table: "made / commanded" is the signed mean speed over the
    command (its range over the episodes in brackets; a negative one walked backwards)."""
    lines = [
        "| env | gait | speed (m/s) | falls | mean speed (m/s) | made / commanded | RMSE v (m/s) "
        "| RMSE R (rad) | RMSE p (m) | solve p50 / p99 (ms) | GN iters |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for m in rows:
        ratio = m.get("made_over_commanded")
        span = m.get("made_over_commanded_range")
        made = "—" if ratio is None else f"{ratio:+.2f}"
        if span is not None:
            made += f" [{span[0]:+.2f}, {span[1]:+.2f}]"
        lines.append(
            f"| {m['env_id'].split('/')[-1]} | {m['gait']} | {m['speed']:.2f} | "
            f"{m['falls']}/{m['episodes']} | {m['mean_speed']:+.2f} | {made} | "
            f"{m['rmse_velocity']:.3f} | "
            f"{m['rmse_orientation']:.3f} | {m['rmse_position']:.3f} | "
            f"{m['mpc']['solve_ms_p50']:.2f} / {m['mpc']['solve_ms_p99']:.2f} | "
            f"{m['mpc']['iterations_mean']:.2f} |"
        )
    return "\n".join(lines)
