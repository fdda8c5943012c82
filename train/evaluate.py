"""Evaluate a trained policy beside the NMPC expert on the same seeds (``so3loco eval``).

POLICY is a student file (``student.zip`` from ``train bc|dagger``, acting in ``"grf"``
mode), a residual run directory (``train residual``, acting in its own action mode) or a
folder ``so3loco export`` wrote (run by ``onnxruntime``, in the mode it records).
Time per action is the mean wall time of one policy call; for the expert, of one NMPC solve.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from so3loco.envs import ACTION_MODES
from so3loco.policies.deployed import DeployedPolicy, is_exported

from .episodes import PolicyJob, run_episodes, run_expert
from .io import FileProblem
from .rollout import (
    Task,
    make_env,
    mean_speed,
    resolve_env_id,
    run_policy,
    summarise,
)
from .run_files import META, MODEL, STUDENT, check_fits, load_student_file, read_meta

__all__ = ["evaluate", "load_policy"]


def load_policy(
    policy_path: str,
    env_id: str,
    gait: str | None = None,
    speed: float | None = 1.5,
    push: float | None = None,
    seconds: float = 10.0,
    env_kwargs: dict | None = None,
) -> tuple:
    """The env of the task in the policy's action mode, its ``act(obs, info)``, and a
    description (``kind``, ``training``). Every file is checked first (``FileProblem``)."""
    env_id = resolve_env_id(env_id)
    path = Path(policy_path)
    if path.is_file() and path.name == MODEL and (path.parent / META).is_file():
        path = path.parent  # a residual run's model.zip: its folder has the rest
    if path.is_dir() and (path / STUDENT).is_file() and not (path / MODEL).exists():
        path = path / STUDENT  # a bc|dagger run folder: its student
    if is_exported(path):
        policy = DeployedPolicy(path)
        spec = policy.spec
        env = make_env(env_id, spec["action"]["mode"], gait, speed, push, seconds, env_kwargs)
        try:
            check_fits(path, policy, env)
        except FileProblem:
            env.close()
            raise

        def act(obs, info):
            return policy.act(obs)

        kind = f"exported {spec['kind']} ({spec['action']['mode']})"
        training = {}
    elif path.is_dir():
        from .residual import load_residual

        meta = read_meta(path, ("config", "timesteps", "wall_s"))
        mode = meta["config"].get("action_mode")
        if mode not in ACTION_MODES:
            raise FileProblem(f"{str(path / META)!r} names the action mode {mode!r}")
        env = make_env(env_id, mode, gait, speed, push, seconds, env_kwargs)
        act, _ = load_residual(path, env, meta)
        kind = f"{meta['config']['algo']} ({mode})"
        training = {"timesteps": meta["timesteps"], "wall_s": meta["wall_s"]}
    elif path.suffix == ".zip" or path.is_file():
        from so3loco.policies.student import numpy_actor

        # the student is the one its train.json recorded, when there is one
        meta = read_meta(path.parent, ()) if (path.parent / META).is_file() else None
        policy = load_student_file(path)
        env = make_env(env_id, "grf", gait, speed, push, seconds, env_kwargs)
        try:
            check_fits(path, policy, env)
        except FileProblem:
            env.close()
            raise
        actor = numpy_actor(policy)

        def act(obs, info):
            return actor(obs)

        kind = "student (grf)"
        training = _student_training(meta)
    else:
        raise FileProblem(
            f"policy {policy_path!r} does not exist: give a student .zip (train bc|dagger) or "
            f"a train residual run folder"
        )
    return env, act, {"kind": kind, "training": training}


def evaluate(
    policy_path: str,
    env_id: str,
    episodes: int = 10,
    seed: int = 10_000,
    gait: str | None = None,
    speed: float | None = 1.5,
    push: float | None = None,
    seconds: float = 10.0,
    env_kwargs: dict | None = None,
    progress: bool = True,
    ray: str | None = None,
) -> dict:
    """The policy and the expert on seeds ``seed, seed + 1, ...``: metrics of both.

    ``ray``: run the episodes as Ray tasks (:func:`so3loco.train.episodes.run_episodes`);
    each worker loads the policy from ``policy_path``, which it must be able to read.
    """
    env_id = resolve_env_id(env_id)
    env, act, described = load_policy(policy_path, env_id, gait, speed, push, seconds, env_kwargs)
    kind, training = described["kind"], described["training"]
    seeds = list(range(seed, seed + episodes))
    if ray is None:
        logs, wall, act_time = run_policy(env, act, episodes, seed, progress=progress, desc="eval")
    else:
        env_items = tuple((env_kwargs or {}).items())
        # absolute: Ray's workers do not start in this directory
        where = str(Path(policy_path).resolve())
        job = PolicyJob(where, Task(env_id, gait, speed, push, seconds, env_items), load_policy)
        logs, _, wall = run_episodes(job, seeds, ray, progress)
        act_time = sum(lg.act_s for lg in logs)
    steps = sum(lg.steps for lg in logs)
    m = summarise(env_id, env.unwrapped.gait.name, logs, wall)
    m["policy"] = str(policy_path)
    m["kind"] = kind
    # what an action costs: the policy's forward pass, and the NMPC its env solves inside
    # env.step where the action mode adds to the NMPC (a residual policy runs both)
    in_step = [s for lg in logs for s in lg.solve_ms]
    m["ms_policy"] = 1e3 * act_time / steps
    m["ms_nmpc_in_step"] = float(np.mean(in_step)) if in_step else 0.0
    m["ms_per_action"] = m["ms_policy"] + m["ms_nmpc_in_step"]
    env.close()
    e_logs, e_wall = run_expert(
        env_id,
        gait,
        speed,
        push,
        episodes,
        seconds,
        seed,
        progress=progress,
        env_kwargs=env_kwargs,
        ray=ray,
    )
    expert = summarise(env_id, m["gait"], e_logs, e_wall)
    solves = np.concatenate([np.asarray(lg.solve_ms) for lg in e_logs])
    expert["ms_per_action"] = float(np.mean(solves))  # mean, like the policy's
    return {
        "policy": m,
        "expert": expert,
        "return_fraction": m["mean_return"] / expert["mean_return"],
        "speedup_per_action": expert["ms_per_action"] / m["ms_per_action"],
        "seeds": seeds,
        "env_kwargs": {
            k: list(v) if isinstance(v, tuple) else v for k, v in (env_kwargs or {}).items()
        },
        "falls": {"policy": m["falls"], "expert": expert["falls"]},
        "mean_speed": {"policy": mean_speed(logs, seconds), "expert": mean_speed(e_logs, seconds)},
        "command": {"speed": speed, "push": push, "seconds": seconds, "gait": m["gait"]},
        "training": training,
    }


def _student_training(meta: dict | None) -> dict | None:
    """Samples and wall time of the ``train bc|dagger`` run (its ``train.json``), if any."""
    if meta is None:
        return None
    if "dataset" in meta:  # train bc --dataset
        return {"algo": "bc", "dataset": meta["dataset"], "samples": meta.get("samples")}
    hist = meta.get("history") or [{}]
    return {
        "algo": "dagger" if meta.get("config", {}).get("rounds", 1) > 1 else "bc",
        "samples": hist[-1].get("samples"),
        "wall_s": hist[-1].get("wall_s"),
    }
