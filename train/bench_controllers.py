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
| backflip_push | QuadrupedBackflipSRB | the back-flip with COM pushes of 0–60 N (and, as      |
| (_100)        |                      | backflip_push_100, of 0–100 N)                        |
| side_back_flip| QuadrupedSideBack    | a side flip (a full turn about x), stand, a back-flip |
|               | FlipSRB              | (:func:`~so3loco.controller.side_back_flip`)          |
| backflip_     | QuadrupedBackflip-v0 | the back-flip articulated (:func:`~so3loco.controller.|
| articulated   |                      | tall_backflip`), legs and motors in MuJoCo            |
| floor_to_wall | QuadrupedFloorToWall | walk to a wall, pitch through 90° onto it, climb      |
|               | SRB                  | 0.5 m (:func:`~so3loco.controller.floor_to_wall`),    |
|               |                      | COM pushes of 0–100 N                                 |

Variants: ``nmpc``; ``convex_mpc_world`` (Di Carlo et al. as published: ZYX angles in the
world frame); ``convex_mpc_surface`` (the state in the contact surface's frame); and, on the
tasks that turn through 90° (``ControllerTask.charts``), ``convex_mpc_pitch_first`` (the
pitch-first chart) and, where the body rolls through 90°, ``convex_mpc_roll_first``.

A flip is counted from the rotation the body accumulates along the reference's turn (a full
turn returns R to the start, so the end pose cannot tell): :func:`turned_fraction`.

Per row: falls, RMSEs of velocity, orientation and position, leg-reach violations (steps ×
stance legs whose massless foot is beyond the leg's length), solve time p50/p99, and the
task's own figure (the turn's radius; the flip's completed turns and landings; the climbs
that end on the wall; for the articulated back-flip also the physics steps in which the leg
controller asked a motor for more than its torque limit). Pin it to
one core for the solve times: ``taskset -c 0 so3loco bench controllers``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from so3loco.controller import default_settings, floor_to_wall, side_back_flip, so3

from .rollout import make_env, mean_speed, run_policy, summarise

__all__ = [
    "TASKS",
    "VARIANTS",
    "ControllerTask",
    "bench_controllers",
    "format_controllers",
    "turned_fraction",
    "flipped_and_stood",
]


@dataclass(frozen=True)
class ControllerTask:
    """One task of the comparison: an env, its kwargs, reset options and episode length."""

    name: str
    env_id: str
    env_kwargs: dict = field(default_factory=dict)
    seconds: float = 10.0
    reset_options: dict | None = None
    charts: tuple[str, ...] = ()
    """The chart variants beyond world and surface that run on it (those of the axes it
    turns through 90° about)."""


_PITCH, _ROLL = ("convex_mpc_pitch_first",), ("convex_mpc_roll_first",)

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
        ControllerTask(
            "turn", "QuadrupedSRB-v0", dict(command=(1.0, 0.0, 1.5), yaw_rate_range=(-1.5, 1.5))
        ),
        ControllerTask("wall", "QuadrupedWallSRB-v0", dict(command=(0.3, 0.0, 0.0))),
        ControllerTask(
            "tilted_start",
            "QuadrupedSRB-v0",
            dict(command=(0.0, 0.0, 0.0)),
            seconds=5.0,
            reset_options={"orientation": (0.5, 0.5, 2.5)},
        ),
        ControllerTask("backflip", "QuadrupedBackflipSRB-v0", seconds=2.5, charts=_PITCH),
        *(
            ControllerTask(
                name,
                "QuadrupedBackflipSRB-v0",
                dict(push_force=(0.0, push)),
                seconds=2.5,
                charts=_PITCH,
            )
            for name, push in (("backflip_push", 60.0), ("backflip_push_100", 100.0))
        ),
        ControllerTask("backflip_articulated", "QuadrupedBackflip-v0", seconds=2.5, charts=_PITCH),
        ControllerTask(
            "side_back_flip",
            "QuadrupedSideBackFlipSRB-v0",
            seconds=side_back_flip().episode_time,
            charts=_PITCH + _ROLL,
        ),
        ControllerTask(
            "floor_to_wall",
            "QuadrupedFloorToWallSRB-v0",
            # the pushes make the seeds differ: from the start's noise alone every seed's
            # climb comes out the same within a few seconds
            dict(push_force=(0.0, 100.0)),
            seconds=floor_to_wall().episode_time,
            charts=_PITCH,
        ),
    )
}

VARIANTS: dict[str, tuple[str, dict]] = {
    "nmpc": ("nmpc", {}),
    "convex_mpc_world": ("convex_mpc", dict(frame="world")),
    "convex_mpc_surface": ("convex_mpc", dict(frame="surface")),
    "convex_mpc_pitch_first": ("convex_mpc", dict(frame="world", chart="yxz")),
    "convex_mpc_roll_first": ("convex_mpc", dict(frame="world", chart="xyz")),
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


def turned_fraction(rotations: np.ndarray, axes: np.ndarray, arc: float) -> float:
    """How much of a maneuver's turn the body did: ``Σ_k Log(R_kᵀ R_k+1) · a_k / arc``.

    ``rotations (K, 3, 3)``: the body's orientation at each step; ``axes (K, 3)``: the unit
    direction of the reference's body rate ``R_dᵀ w_d`` at each step, where the reference
    stops turning the last direction it turned about (zero before it first turns: a turn the
    body finishes on the ground after the reference's counts); ``arc``: the reference's
    ``∫ ‖ω‖ dt`` (rad). 1 is the whole
    turn; a body that stays as it is gets 0, one that turns back and forth about the
    reference's axis gets what it turned net.
    """
    R = np.asarray(rotations, dtype=float)
    if len(R) < 2 or arc <= 0.0:
        return 0.0
    steps = so3.log(np.einsum("kji,kjl->kil", R[:-1], R[1:]))  # body frame, step k → k+1
    return float(np.sum(steps * np.asarray(axes, dtype=float)[:-1]) / arc)


def _record_turn(log, env, info) -> None:
    """The body's orientation and the direction of the reference's body rate, step by step
    (:func:`turned_fraction`), and the last orientation error."""
    u = env.unwrapped
    run = u.loop.run
    ref = run.reference(0)
    rate = ref.R[0].T @ ref.w[0]
    speed = float(np.linalg.norm(rate))
    log.extra.setdefault("R", []).append(u.state.R.copy())
    axes = log.extra.setdefault("axes", [])
    axes.append(rate / speed if speed > 1e-9 else (axes[-1] if axes else np.zeros(3)))
    if "arc" not in log.extra:  # the reference's whole turn, once an episode
        log.extra["arc"] = run.maneuver.arc()
    log.extra["final_error"] = info.get("errors", {}).get("orientation", np.inf)
    fidelity = u.fidelity
    if hasattr(fidelity, "saturated_steps"):  # the articulated legs' motors
        log.extra["saturated_steps"] = fidelity.saturated_steps
        log.extra["physics_steps"] = log.extra.get("physics_steps", 0) + u.physics_steps


def turns_of(log) -> float:
    """:func:`turned_fraction` of a log :func:`_record_turn` kept (0 for none)."""
    x = log.extra
    return turned_fraction(np.array(x.get("R", [])), np.array(x.get("axes", [])), x.get("arc", 0))


def flipped_and_stood(log) -> bool:
    """The maneuver's whole turn (≥ 0.95 of it, :func:`turned_fraction`), no fall, within
    0.2 rad of the reference's orientation at the end."""
    return (not log.fell) and turns_of(log) >= 0.95 and log.extra.get("final_error", np.inf) < 0.2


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


_CHART_VARIANTS = _PITCH + _ROLL


def _variants_for(task: ControllerTask, names: tuple[str, ...]) -> list[str]:
    return [n for n in names if n not in _CHART_VARIANTS or n in task.charts]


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
            run = env.unwrapped.loop.run  # a maneuver with a flight is a flip
            flips = run is not None and run.maneuver.flies
            on_step = (
                _record_turn
                if flips
                else {
                    "turn": _record_path,
                    "floor_to_wall": _record_climb,
                }.get(t)
            )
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
            if flips:
                row["flips"] = int(sum(flipped_and_stood(lg) for lg in logs))
                row["turns_mean"] = float(np.mean([turns_of(lg) for lg in logs]))
                if any("saturated_steps" in lg.extra for lg in logs):
                    row["saturated_steps"] = int(sum(lg.extra["saturated_steps"] for lg in logs))
                    row["physics_steps"] = int(sum(lg.extra["physics_steps"] for lg in logs))
                for lg in logs:  # the per-step rotations are not results
                    lg.extra.pop("R", None)
                    lg.extra.pop("axes", None)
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
        if "saturated_steps" in r:
            figure += (
                f"; a motor past its limit in {r['saturated_steps']} of "
                f"{r['physics_steps']} physics steps"
            )
        if "climbs" in r:
            figure = f"on the wall {r['climbs']}/{r['episodes']}"
        lines.append(
            f"| {r['task']} | {r['variant']} | {r['falls']}/{r['episodes']} "
            f"| {r['rmse_velocity']:.3f} | {r['rmse_orientation']:.3f} | {r['rmse_position']:.3f} "
            f"| {r['reach_violations']} | {r['solve_ms_p50']:.2f} / {r['solve_ms_p99']:.2f} "
            f"| {figure} |"
        )
    return "\n".join(lines)
