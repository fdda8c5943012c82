"""Why SO(3): the NMPC beside the Euler-angle convex MPC on the tasks where orientation matters.

``so3loco bench controllers`` runs every task × controller variant over the same seeds, the
same planner and the same horizon, weights and force limits (the convex MPC's defaults are
the NMPC's), with the controller's forces acting alone (``"residual"`` mode, zero residual):

| task          | env                  | what it asks                                          |
|---------------|----------------------|-------------------------------------------------------|
| trot          | QuadrupedSRB-v0      | trot 1.5 m/s, COM pushes of 0–100 N                   |
| torque_push   | QuadrupedSRB-v0      | trot 1.5 m/s, pushes of 0–250 N acting 0.3 m off the  |
|               |                      | COM (they carry up to 75 N m of torque)               |
| turn          | QuadrupedSRB-v0      | 1.0 m/s at 1.5 rad/s: a circle of radius 0.667 m      |
| wall          | QuadrupedWallSRB-v0  | climb the wall at 0.3 m/s                             |
| tilted_start  | QuadrupedSRB-v0      | start rolled and pitched 0.5 rad, yawed 2.5 rad from  |
|               |                      | the reference, trot in place, recover                 |
| backflip      | QuadrupedBackflipSRB | the back-flip maneuver (:mod:`so3loco.controller.     |
|               |                      | maneuvers`): crouch, jump, a full turn, land, stand   |
| floor_to_wall | QuadrupedFloorToWall | walk to a wall, pitch through 90° onto it, climb      |
|               | SRB                  | 0.5 m (:func:`~so3loco.controller.floor_to_wall`),    |
|               |                      | COM pushes of 0–100 N                                 |

Variants: ``nmpc``; ``convex_mpc_world`` (Di Carlo et al. as published: ZYX angles in the
world frame); ``convex_mpc_surface`` (the state in the contact surface's frame); and
``convex_mpc_pitch_first`` (the pitch-first chart) on the tasks that pitch through 90°.

Per row: falls, RMSEs of velocity, orientation and position, leg-reach violations (steps ×
stance legs whose massless foot is beyond the leg's length), solve time p50/p99, and the
task's own figure (the turn's radius; the flip's completed turns and landings; the climbs
that end on the wall). Pin it to
one core for the solve times: ``taskset -c 0 so3loco bench controllers``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from so3loco.controller import default_settings, floor_to_wall

from .rollout import make_env, mean_speed, run_policy, summarise

__all__ = ["TASKS", "VARIANTS", "ControllerTask", "bench_controllers", "format_controllers"]


@dataclass(frozen=True)
class ControllerTask:
    """One task of the comparison: an env, its kwargs, reset options and episode length."""

    name: str
    env_id: str
    env_kwargs: dict = field(default_factory=dict)
    seconds: float = 10.0
    reset_options: dict | None = None
    pitches_through_90: bool = False
    """True where the body pitches past ±90° (the ZYX chart's singularity)."""


TASKS: dict[str, ControllerTask] = {
    t.name: t
    for t in (
        ControllerTask(
            "trot", "QuadrupedSRB-v0", dict(command=(1.5, 0.0, 0.0), push_force=(0.0, 100.0))
        ),
        ControllerTask(
            "torque_push",
            "QuadrupedSRB-v0",
            dict(command=(1.5, 0.0, 0.0), push_force=(0.0, 250.0), push_offset=0.3),
        ),
        ControllerTask("turn", "QuadrupedSRB-v0", dict(command=(1.0, 0.0, 1.5))),
        ControllerTask("wall", "QuadrupedWallSRB-v0", dict(command=(0.3, 0.0, 0.0))),
        ControllerTask(
            "tilted_start",
            "QuadrupedSRB-v0",
            dict(command=(0.0, 0.0, 0.0)),
            seconds=5.0,
            reset_options={"orientation": (0.5, 0.5, 2.5)},
        ),
        ControllerTask("backflip", "QuadrupedBackflipSRB-v0", seconds=2.5, pitches_through_90=True),
        ControllerTask(
            "floor_to_wall",
            "QuadrupedFloorToWallSRB-v0",
            # the pushes make the seeds differ: from the start's noise alone every seed's
            # climb comes out the same within a few seconds
            dict(push_force=(0.0, 100.0)),
            seconds=floor_to_wall().episode_time,
            pitches_through_90=True,
        ),
    )
}

VARIANTS: dict[str, tuple[str, dict]] = {
    "nmpc": ("nmpc", {}),
    "convex_mpc_world": ("convex_mpc", dict(frame="world")),
    "convex_mpc_surface": ("convex_mpc", dict(frame="surface")),
    "convex_mpc_pitch_first": ("convex_mpc", dict(frame="world", chart="yxz")),
}
"""Variant -> (controller, settings fields over the surface's defaults)."""


def circle_radius(xy: np.ndarray) -> float:
    """Least-squares circle through points ``(K, 2)``: ``x² + y² + D x + E y + F = 0``."""
    A = np.c_[xy, np.ones(len(xy))]
    D, E, F = np.linalg.lstsq(A, -(xy**2).sum(axis=1), rcond=None)[0]
    return float(np.sqrt(max(D * D / 4 + E * E / 4 - F, 0.0)))


def _record_path(log, env, info) -> None:
    if info.get("time", 0.0) >= 2.0 and "errors" in info:  # after the turn has settled
        log.extra.setdefault("xy", []).append(env.unwrapped.state.p[:2].copy())


def _record_turn(log, env, info) -> None:
    """Accumulate the rotation about the body's y axis (the flip's turn), step by step."""
    from so3loco.controller import so3

    R = env.unwrapped.state.R
    prev = log.extra.get("R_prev")
    if prev is not None:
        log.extra["pitch"] = log.extra.get("pitch", 0.0) + float(so3.log(prev.T @ R)[1])
    log.extra["R_prev"] = R
    log.extra["final_error"] = info.get("errors", {}).get("orientation", np.inf)


def flipped_and_stood(log) -> bool:
    """A full turn (≥ 0.95 of 2π about the body's y axis), no fall, upright at the end."""
    turns = abs(log.extra.get("pitch", 0.0)) / (2 * np.pi)
    return (not log.fell) and turns >= 0.95 and log.extra.get("final_error", np.inf) < 0.2


_ON_WALL = 0.05  # m: a foot this close to the wall's plane stands on it


def _record_climb(log, env, info) -> None:
    """Keep the last state's figures: orientation and position errors, feet on the wall."""
    u = env.unwrapped
    errors = info.get("errors", {})
    log.extra["final_error"] = errors.get("orientation", np.inf)
    log.extra["final_position_error"] = errors.get("position", np.inf)
    feet = u.fidelity.feet()
    log.extra["feet_on_wall"] = int(np.sum(u.terrain.wall_x - feet[:, 0] < _ON_WALL))


def climbed(log, n_legs: int = 4) -> bool:
    """The climb ended on the wall: no fall, every foot on the wall, the body within 0.2 rad
    of the reference's orientation and 0.1 m of its position."""
    x = log.extra
    return (
        (not log.fell)
        and x.get("feet_on_wall", 0) == n_legs
        and x.get("final_error", np.inf) < 0.2
        and x.get("final_position_error", np.inf) < 0.1
    )


def _variants_for(task: ControllerTask, names: tuple[str, ...]) -> list[str]:
    return [n for n in names if n != "convex_mpc_pitch_first" or task.pitches_through_90]


def bench_controllers(
    tasks: tuple[str, ...] = tuple(TASKS),
    variants: tuple[str, ...] = tuple(VARIANTS),
    episodes: int = 10,
    seed: int = 0,
    progress: bool = True,
) -> dict:
    """Every task × variant on seeds ``seed … seed + episodes − 1``; one row each."""
    for t in tasks:
        if t not in TASKS:
            raise ValueError(f"unknown task {t!r}; valid tasks: {list(TASKS)}")
    for v in variants:
        if v not in VARIANTS:
            raise ValueError(f"unknown variant {v!r}; valid variants: {list(VARIANTS)}")
    if episodes < 1:
        raise ValueError(f"need episodes >= 1, got {episodes}")
    rows = []
    for t in tasks:
        task = TASKS[t]
        for v in _variants_for(task, variants):
            controller, overrides = VARIANTS[v]
            plain = make_env(task.env_id, env_kwargs=dict(task.env_kwargs)).unwrapped
            config = default_settings(controller, plain.surface, plain.gait, **overrides)
            env = make_env(
                task.env_id,
                "residual",
                seconds=task.seconds,
                env_kwargs=dict(task.env_kwargs),
                controller=controller,
                controller_config=config,
            )
            on_step = {
                "turn": _record_path,
                "backflip": _record_turn,
                "floor_to_wall": _record_climb,
            }.get(t)
            zero = np.zeros(env.action_space.shape, dtype=np.float32)
            logs, wall, _ = run_policy(
                env,
                lambda obs, info, zero=zero: zero,
                episodes,
                seed,
                progress=progress,
                desc=f"{t} {v}",
                reset_options=task.reset_options,
                on_step=on_step,
            )
            gait = env.unwrapped.gait.name
            env.close()
            m = summarise(task.env_id, gait, logs, wall)
            row = {
                "task": t,
                "variant": v,
                "falls": m["falls"],
                "episodes": m["episodes"],
                "rmse_velocity": m["rmse_velocity"],
                "rmse_orientation": m["rmse_orientation"],
                "rmse_position": m["rmse_position"],
                "reach_violations": m["reach_violations"],
                "solve_ms_p50": m["mpc"]["solve_ms_p50"],
                "solve_ms_p99": m["mpc"]["solve_ms_p99"],
                "mean_speed": mean_speed(logs, task.seconds),
                "fall_reasons": m["fall_reasons"],
            }
            if t == "turn":
                cmd = task.env_kwargs["command"]
                radii = [circle_radius(np.array(lg.extra["xy"])) for lg in logs if lg.extra]
                row["radius"] = float(np.mean(radii)) if radii else float("nan")
                row["radius_commanded"] = cmd[0] / cmd[2]
                row["radius_error"] = row["radius"] / row["radius_commanded"] - 1.0
            if t == "backflip":
                row["flips"] = int(sum(flipped_and_stood(lg) for lg in logs))
                row["turns_mean"] = float(
                    np.mean([abs(lg.extra.get("pitch", 0.0)) / (2 * np.pi) for lg in logs])
                )
            if t == "floor_to_wall":
                row["climbs"] = int(sum(climbed(lg, env.unwrapped.robot.n_legs) for lg in logs))
            rows.append(row)
    return {"episodes": episodes, "seeds": list(range(seed, seed + episodes)), "rows": rows}


def format_controllers(result: dict) -> str:
    """The comparison as a markdown table (the README's "Why SO(3)" table)."""
    lines = [
        "| task | controller | falls | RMSE v (m/s) | RMSE R (rad) | RMSE p (m) | reach viol. "
        "| solve p50 / p99 (ms) | task figure |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result["rows"]:
        figure = ""
        if "radius" in r:
            figure = f"radius {r['radius']:.3f} m ({100 * r['radius_error']:+.1f} %)"
        if "flips" in r:
            figure = f"flipped and stood {r['flips']}/{r['episodes']}"
        if "climbs" in r:
            figure = f"on the wall {r['climbs']}/{r['episodes']}"
        lines.append(
            f"| {r['task']} | {r['variant']} | {r['falls']}/{r['episodes']} "
            f"| {r['rmse_velocity']:.3f} | {r['rmse_orientation']:.3f} | {r['rmse_position']:.3f} "
            f"| {r['reach_violations']} | {r['solve_ms_p50']:.2f} / {r['solve_ms_p99']:.2f} "
            f"| {figure} |"
        )
    return "\n".join(lines)
