"""Fig. 3 of the paper: quadruped trot at 1.5 m/s under random 3-D pushes of 0–100 N.

Three panels: push magnitude with the orientation and position errors (their RMSE in the
legend); GN iterations per step; histogram of the NMPC solve time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .episodes import run_expert
from .io import atomic_write, write_json
from .rollout import CONTROL_PERIOD, summarise

__all__ = ["paper_fig3"]


def paper_fig3(
    out: str | Path,
    env_id: str = "so3loco/QuadrupedSRB-v0",
    seconds: float = 10.0,
    seed: int = 0,
    progress: bool = True,
) -> dict:
    """Run the experiment, write ``fig3.png`` and ``fig3.json`` in ``out``; return the metrics."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    logs, wall = run_expert(
        env_id,
        gait="trot",
        speed=1.5,
        push=100.0,
        episodes=1,
        seconds=seconds,
        seed=seed,
        progress=progress,
    )
    log = logs[0]
    metrics = summarise(env_id, "trot", logs, wall, speed=1.5, push_max_n=100.0, seconds=seconds)
    t = np.asarray(log.time)
    fig, axes = plt.subplots(3, 1, figsize=(8, 9), constrained_layout=True)
    ax = axes[0]
    ax.plot(t, log.push, color="0.5", label="push |F| (N)")
    ax.set_ylabel("push (N)")
    ax.set_xlabel("time (s)")
    ax2 = ax.twinx()
    ax2.plot(
        t,
        log.err_orientation,
        color="C0",
        label=f"‖Log(R_dᵀR)‖, RMSE {metrics['rmse_orientation']:.3f} rad",
    )
    ax2.plot(
        t, log.err_position, color="C3", label=f"‖p − p_d‖, RMSE {metrics['rmse_position']:.3f} m"
    )
    ax2.set_ylabel("error (rad, m)")
    lines = ax.get_lines() + ax2.get_lines()
    ax.legend(lines, [ln.get_label() for ln in lines], loc="upper right", fontsize=8)
    ax.set_title(
        f"{metrics['env_id']} trot 1.5 m/s, pushes 0–100 N ({'fell' if log.fell else 'no fall'})"
    )
    axes[1].step(np.arange(len(log.iterations)) * CONTROL_PERIOD, log.iterations, where="post")
    axes[1].set_ylabel("GN iterations")
    axes[1].set_xlabel("time (s)")
    axes[2].hist(log.solve_ms, bins=40, color="C2")
    m = metrics["mpc"]
    axes[2].set_xlabel(
        f"NMPC solve time (ms): p50 {m['solve_ms_p50']:.2f}, p99 {m['solve_ms_p99']:.2f}"
    )
    axes[2].set_ylabel("steps")
    atomic_write(out / "fig3.png", lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    series = {
        "time": log.time,
        "push_n": log.push,
        "err_orientation": log.err_orientation,
        "err_position": log.err_position,
        "iterations": log.iterations,
        "solve_ms": log.solve_ms,
    }
    write_json(out / "fig3.json", {"metrics": metrics, "series": series})
    return metrics
