"""Ablation of the force weight R̃ and the force reference u_d (``so3loco bench weights``).

Quadruped SRB: trot at 1.5 m/s with 0–100 N pushes, and standing still, for each
(force_reference, R̃); the NMPC docstring quotes this table.
"""

from __future__ import annotations

from so3loco.controller import NMPCConfig, default_settings

from .episodes import run_expert
from .rollout import summarise

__all__ = ["bench_weights", "format_weights"]


def bench_weights(
    episodes: int = 5,
    seconds: float = 10.0,
    r_values=(1e-5, 1e-6),
    references=("weight", "zero"),
    progress: bool = True,
    ray: str | None = None,
) -> list[dict]:
    rows = []
    for ref in references:
        for r in r_values:
            for gait, speed, push in (("trot", 1.5, 100.0), ("stand", 0.0, None)):
                cfg = NMPCConfig(r_force=(r, r, r), force_reference=ref)
                logs, wall = run_expert(
                    "QuadrupedSRB-v0",
                    gait=gait,
                    speed=speed,
                    push=push,
                    episodes=episodes,
                    seconds=seconds,
                    progress=progress,
                    env_kwargs=dict(controller_config=cfg),
                    ray=ray,
                )
                m = summarise("QuadrupedSRB-v0", gait, logs, wall)
                rows.append(
                    {
                        "force_reference": ref,
                        "r_force": r,
                        "gait": gait,
                        "falls": m["falls"],
                        "episodes": m["episodes"],
                        "rmse_velocity": m["rmse_velocity"],
                        "rmse_orientation": m["rmse_orientation"],
                        "rmse_position": m["rmse_position"],
                        "iterations_mean": m["mpc"]["iterations_mean"],
                    }
                )
    return rows


def format_weights(rows: list[dict]) -> str:
    lines = ["u_d     R̃      gait   falls  RMSE v (m/s)  RMSE R (rad)  RMSE p (m)  iters"]
    for r in rows:
        lines.append(
            f"{r['force_reference']:<7} {r['r_force']:<6.0e} {r['gait']:<6} "
            f"{r['falls']}/{r['episodes']:<4} {r['rmse_velocity']:12.3f} "
            f"{r['rmse_orientation']:13.3f} {r['rmse_position']:11.3f} "
            f"{r['iterations_mean']:6.2f}"
        )
    return "\n".join(lines)


def weights_table(rows: list[dict]) -> str:
    """The results README's markdown table, the defaults' rows in bold."""
    default = default_settings("nmpc")
    lines = [
        "| u_d | R̃ (1/N²) | gait | falls | RMSE v | RMSE R | RMSE p | GN iters |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        u_d, r_force = r["force_reference"], f"{r['r_force']:.0e}".replace("e-0", "e-")
        if u_d == default.force_reference and r["r_force"] == default.r_force[0]:
            u_d, r_force = f"**{u_d}**", f"**{r_force}**"
        lines.append(
            f"| {u_d} | {r_force} | {r['gait']} | {r['falls']}/{r['episodes']} "
            f"| {r['rmse_velocity']:.3f} | {r['rmse_orientation']:.3f} "
            f"| {r['rmse_position']:.3f} | {r['iterations_mean']:.2f} |"
        )
    return "\n".join(lines)
