"""Run the NMPC expert in an environment and summarise what it did.

The expert is the env's own NMPC: ``action_mode="residual"`` with a zero residual applies
exactly the NMPC's first forces (one solve per 25 ms step).

Metrics (``summarise``):

    rmse_velocity     sqrt(mean ‖v − v_d‖²)            m/s, COM velocity vs command
    rmse_orientation  sqrt(mean ‖Log(R_dᵀ R)‖²)       rad
    rmse_position     sqrt(mean ‖p − p_d‖²)            m, vs the integrated reference
    reach_violations  Σ steps × stance legs with the foot beyond the leg's length (SRB)
    mpc.solve_ms_*    percentiles of the whole NMPC solve time per step
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import so3loco.envs  # noqa: F401  (registers the ids)
from so3loco.envs import env_ids
from so3loco.envs.registry import CONTROL_PERIOD

__all__ = [
    "CONTROL_PERIOD",
    "EpisodeLog",
    "episode_steps",
    "make_env",
    "resolve_env_id",
    "run_policy",
    "summarise",
    "task_kwargs",
    "Task",
]


def episode_steps(seconds: float) -> int:
    """Env steps in an episode of ``seconds`` (s)."""
    return int(round(seconds / CONTROL_PERIOD))


def resolve_env_id(name: str) -> str:
    """Accept ``so3loco/X-v0`` or ``X-v0``; ``ValueError`` naming the valid ids otherwise."""
    full = name if name.startswith("so3loco/") else f"so3loco/{name}"
    ids = env_ids()
    if full not in ids:
        raise ValueError(f"unknown environment {name!r}; valid ids: {list(ids)}")
    return full


@dataclass
class EpisodeLog:
    """Per-step records of one episode."""

    seed: int
    time: list = field(default_factory=list)
    push: list = field(default_factory=list)
    err_velocity: list = field(default_factory=list)
    err_orientation: list = field(default_factory=list)
    err_position: list = field(default_factory=list)
    solve_ms: list = field(default_factory=list)
    iterations: list = field(default_factory=list)
    failures: int = 0
    ret: float = 0.0
    steps: int = 0
    fell: bool = False
    fall_reason: str | None = None
    travel: float = 0.0  # tangential displacement of the COM over the episode (m)
    reach_violations: int = 0  # steps × stance legs beyond the leg's reach (SRB)
    act_s: float = 0.0  # wall time spent choosing the actions (s)
    extra: dict = field(default_factory=dict)  # task-specific records (``on_step``)


def mean_speed(logs: list[EpisodeLog], seconds: float) -> float:
    """Distance made good per episode over its nominal length ``seconds`` (m/s), averaged.

    A fall ends the distance but not the clock: a robot that stops or falls early scores low.
    """
    return sum(lg.travel for lg in logs) / (len(logs) * seconds)


def task_kwargs(
    action_mode: str = "residual",
    gait: str | None = None,
    speed: float | None = None,
    push: float | None = None,
    env_kwargs: dict | None = None,
    **extra,
) -> dict:
    """The env kwargs of a rollout task: forward ``speed``, pushes up to ``push`` N, and
    ``env_kwargs`` over the rest. Solve times are reported (``report_timing``) unless
    ``extra`` or ``env_kwargs`` say otherwise."""
    kwargs = dict(action_mode=action_mode, gait=gait, report_timing=True)
    if speed is not None:
        kwargs["command"] = (float(speed), 0.0, 0.0)
    if push:
        kwargs["push_force"] = (0.0, float(push))
    kwargs.update(extra)
    kwargs.update(env_kwargs or {})
    return kwargs


def make_env(
    env_id: str,
    action_mode: str = "residual",
    gait: str | None = None,
    speed: float | None = None,
    push: float | None = None,
    seconds: float = 10.0,
    env_kwargs: dict | None = None,
    **extra,
):
    """``gym.make`` of a rollout task (:func:`task_kwargs`) with episodes of ``seconds``.

    Solve times are reported (``report_timing``): rollouts, evaluations and datasets quote them.
    """
    kwargs = task_kwargs(action_mode, gait, speed, push, env_kwargs, **extra)
    return gym.make(resolve_env_id(env_id), max_episode_steps=episode_steps(seconds), **kwargs)


@dataclass(frozen=True)
class Task:
    """What episodes are asked to do: the env, its gait, the forward ``speed`` (m/s), pushes up
    to ``push`` N, the episode length and extra env kwargs as (name, value) pairs (a tuple, so
    a task is hashable and pickles to a Ray task as plain data)."""

    env_id: str
    gait: str | None = None
    speed: float | None = None
    push: float | None = None
    seconds: float = 10.0
    env_kwargs: tuple = ()

    def make(self, action_mode: str, **extra):
        """:func:`make_env` of this task in ``action_mode``, with ``extra`` env kwargs."""
        return make_env(
            self.env_id,
            action_mode,
            self.gait,
            self.speed,
            self.push,
            self.seconds,
            dict(self.env_kwargs),
            **extra,
        )

    def make_vector(
        self,
        action_mode: str,
        num_envs: int,
        workers: int = 1,
        autoreset_mode: str = "next_step",
        **extra,
    ):
        """``gym.make_vec`` of this task: a
        :class:`~so3loco.envs.vectorized.vector.LeggedVectorEnv` of ``num_envs`` envs in
        ``workers`` processes."""
        kwargs = task_kwargs(
            action_mode, self.gait, self.speed, self.push, dict(self.env_kwargs), **extra
        )
        return gym.make_vec(
            resolve_env_id(self.env_id),
            num_envs=num_envs,
            workers=workers,
            autoreset_mode=autoreset_mode,
            max_episode_steps=episode_steps(self.seconds),
            **kwargs,
        )


def run_policy(
    env,
    act,
    episodes: int = 1,
    seed: int = 0,
    video_frames: list | None = None,
    progress: bool = True,
    desc: str = "rollout",
    reset_options: dict | None = None,
    on_step=None,
) -> tuple[list[EpisodeLog], float, float]:
    """Roll out ``act(obs, info) -> action`` in ``env`` for ``episodes`` seeded episodes.

    Returns the logs, the wall time spent stepping (s) and the time spent in ``act`` (s).
    ``video_frames``: when a list, the first episode's rendered frames are appended to it.
    ``reset_options`` go to every ``env.reset``; ``on_step(log, env, info)``, when given, is
    called after every step (task-specific measurements).
    """
    if episodes < 1:
        raise ValueError(f"need episodes >= 1, got {episodes}")
    steps = env.spec.max_episode_steps
    logs: list[EpisodeLog] = []
    wall = act_time = 0.0
    bar = tqdm(total=episodes * steps, desc=desc, unit="step", disable=not progress, leave=False)
    for ep in range(episodes):
        log = EpisodeLog(seed=seed + ep)
        obs, info = env.reset(seed=seed + ep, options=reset_options)
        start = env.unwrapped.state.p.copy()
        c = env.unwrapped.command
        asked = env.unwrapped.surface.frame @ np.array([c.vx, c.vy, 0.0])
        _record_mpc(log, info)
        t0 = time.perf_counter()
        for _ in range(steps):
            ta = time.perf_counter()
            action = act(obs, info)
            log.act_s += time.perf_counter() - ta
            obs, reward, terminated, truncated, info = env.step(action)
            log.steps += 1
            log.ret += float(reward)
            if "errors" in info:
                log.time.append(info["time"])
                log.push.append(float(np.linalg.norm(info["push_force"])))
                log.err_velocity.append(info["errors"]["velocity"])
                log.err_orientation.append(info["errors"]["orientation"])
                log.err_position.append(info["errors"]["position"])
                log.reach_violations += int(info.get("reach_violations", 0))
            _record_mpc(log, info)
            if on_step is not None:
                on_step(log, env, info)
            if video_frames is not None and ep == 0 and log.steps % 2 == 0:
                video_frames.append(env.render())
            bar.update(1)
            if terminated or truncated:
                log.fell = bool(terminated)
                log.fall_reason = info.get("fall_reason")
                break
        wall += time.perf_counter() - t0
        act_time += log.act_s
        surface = env.unwrapped.surface
        made = surface.project(env.unwrapped.state.p) - surface.project(start)
        # the distance made good, signed along the command it started with (backwards: < 0)
        log.travel = float(np.linalg.norm(made)) * (-1.0 if made @ asked < 0.0 else 1.0)
        bar.update(steps - log.steps)
        logs.append(log)
    bar.close()
    return logs, wall, act_time


def _record_mpc(log: EpisodeLog, info: dict) -> None:
    mpc = info.get("mpc")
    if mpc is None:
        return
    log.extra.setdefault("controller", mpc.get("controller"))
    log.solve_ms.append(mpc["solve_ms"])
    log.iterations.append(mpc["iterations"])
    if mpc["fallback"] or mpc["status"].startswith("qp_failed"):
        log.failures += 1


def _rmse(values: list[list[float]]) -> float:
    flat = np.concatenate([np.asarray(v, dtype=float) for v in values]) if values else np.zeros(0)
    return float(np.sqrt(np.mean(flat**2))) if flat.size else float("nan")


def _mpc_summary(solve: np.ndarray, iters: np.ndarray, failures: int) -> dict:
    """Percentiles of the solve time (ms) and iterations; NaN when nothing was solved."""
    if solve.size == 0:
        nan = float("nan")
        return {
            "solve_ms_p50": nan,
            "solve_ms_p90": nan,
            "solve_ms_p99": nan,
            "solve_ms_max": nan,
            "iterations_mean": nan,
            "iterations_max": 0,
            "solves": 0,
            "failures": int(failures),
        }
    return {
        "solve_ms_p50": float(np.percentile(solve, 50)),
        "solve_ms_p90": float(np.percentile(solve, 90)),
        "solve_ms_p99": float(np.percentile(solve, 99)),
        "solve_ms_max": float(np.max(solve)),
        "iterations_mean": float(np.mean(iters)),
        "iterations_max": int(np.max(iters)),
        "solves": int(solve.size),
        "failures": int(failures),
    }


def summarise(env_id: str, gait: str, logs: list[EpisodeLog], wall: float, **extra) -> dict:
    """The metrics dictionary written to ``metrics.json``."""
    solve = np.concatenate([np.asarray(lg.solve_ms) for lg in logs])
    iters = np.concatenate([np.asarray(lg.iterations) for lg in logs])
    falls = sum(lg.fell for lg in logs)
    steps = sum(lg.steps for lg in logs)
    metrics = {
        "env_id": resolve_env_id(env_id),
        "gait": gait,
        "episodes": len(logs),
        "falls": falls,
        "fall_rate": falls / len(logs),
        "fall_reasons": [lg.fall_reason for lg in logs if lg.fell],
        "mean_return": float(np.mean([lg.ret for lg in logs])),
        "rmse_velocity": _rmse([lg.err_velocity for lg in logs]),
        "rmse_orientation": _rmse([lg.err_orientation for lg in logs]),
        "rmse_position": _rmse([lg.err_position for lg in logs]),
        "env_steps": steps,
        "env_steps_per_s": steps / wall if wall > 0 else float("nan"),
        "seeds": [lg.seed for lg in logs],
        "reach_violations": int(sum(lg.reach_violations for lg in logs)),
        "controller": next(
            (lg.extra["controller"] for lg in logs if "controller" in lg.extra), None
        ),
        "mpc": _mpc_summary(solve, iters, sum(lg.failures for lg in logs)),
    }
    metrics.update(extra)
    return metrics


def format_table(metrics: dict) -> str:
    """A short human-readable summary."""
    m = metrics["mpc"]
    rows = [
        ("env", metrics["env_id"]),
        ("gait", str(metrics["gait"])),
        *(
            [
                (
                    "command (v_x, v_y, yaw rate)",
                    "sampled per episode from the id's ranges"
                    if metrics["command"][0] is None
                    else str(tuple(metrics["command"])),
                )
            ]
            if "command" in metrics
            else []
        ),
        ("episodes / falls", f"{metrics['episodes']} / {metrics['falls']}"),
        ("mean return", f"{metrics['mean_return']:.2f}"),
        *(
            [("mean speed (m/s)", f"{metrics['mean_speed']:.3f}")]
            if "mean_speed" in metrics
            else []
        ),
        ("RMSE velocity (m/s)", f"{metrics['rmse_velocity']:.4f}"),
        ("RMSE orientation (rad)", f"{metrics['rmse_orientation']:.4f}"),
        ("RMSE position (m)", f"{metrics['rmse_position']:.4f}"),
        ("env steps / s", f"{metrics['env_steps_per_s']:.1f}"),
        (
            f"{metrics.get('controller', 'nmpc')} solve ms p50/p90/p99/max",
            f"{m['solve_ms_p50']:.2f} / {m['solve_ms_p90']:.2f} / {m['solve_ms_p99']:.2f} / "
            f"{m['solve_ms_max']:.2f}",
        ),
        ("iterations mean / max", f"{m['iterations_mean']:.2f} / {m['iterations_max']}"),
        ("QP failures", str(m["failures"])),
        ("leg-reach violations", str(metrics.get("reach_violations", 0))),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)
