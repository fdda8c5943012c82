"""DAgger (and BC, its first round) with the env's NMPC labels, on an SB3 student policy.

Round 0 rolls out the expert itself (``β = 1``): behaviour cloning. Each later round rolls
out the current student, labels every visited state with the NMPC's action
(``info["expert_action"]``, ``expert_labels=True``), adds the pairs to the dataset and refits
the student on all of it (Ross et al., 2011, with β = 0 after round 0).
"""

from __future__ import annotations

import io
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .episodes import map_seeds
from .io import FileProblem, atomic_folder, atomic_write, file_sha256, read_json, write_json
from .rollout import Task, make_env
from .run_files import META, STUDENT
from .rundir import RUN, check_resumable, claim, config_json

__all__ = ["DaggerConfig", "train_dagger", "train_bc_from_dataset", "label_episode", "LabelJob"]


def save_student(policy, path: str | Path) -> Path:
    """Write a student's file atomically (:func:`~so3loco.train.io.atomic_write`: a
    temporary file beside ``path``, renamed; the usual file mode)."""
    from so3loco.policies.student import student_bytes

    data = student_bytes(policy)
    return atomic_write(Path(path), lambda tmp: Path(tmp).write_bytes(data))


@dataclass(frozen=True)
class DaggerConfig:
    """Settings of a DAgger run (``rounds=1`` is plain BC on expert rollouts)."""

    env_id: str = "QuadrupedSRB-v0"
    """Environment id; made with action_mode="grf" and expert_labels=True."""
    gait: str | None = None
    speed: float | None = 1.5
    """Forward speed command (m/s); None samples commands per episode."""
    push: float | None = 100.0
    """Largest random push (N); None for no pushes."""
    rounds: int = 4
    episodes_per_round: int = 4
    seconds: float = 10.0
    """Episode length (s)."""
    env_kwargs: tuple = ()
    """Extra env kwargs as (name, value) pairs: terrain, observation blocks, randomization."""
    epochs: int = 30
    batch_size: int = 256
    lr: float = 1e-3
    net_arch: tuple[int, ...] = (64, 64)
    """Student hidden layer sizes (tanh)."""
    seed: int = 0
    out: str = "runs/dagger"


ROUNDS = "rounds"
"""Per-round checkpoints: ``rounds/round_NNN`` (the student, its optimiser, the new samples)."""


def _save_round(folder: Path, r: int, policy, obs: np.ndarray, acts: np.ndarray, history) -> None:
    """Round ``r``'s checkpoint: weights and Adam state, the round's new samples, the history."""
    import torch as th

    with atomic_folder(folder / f"round_{r:03d}") as tmp:
        state = io.BytesIO()  # in memory first: torch reports a full disk as a RuntimeError
        th.save({"policy": policy.state_dict(), "optimizer": policy.optimizer.state_dict()}, state)
        (tmp / "state.pt").write_bytes(state.getvalue())
        np.savez(tmp / "samples.npz", obs=obs, actions=acts)
        write_json(tmp / "history.json", {"history": history})


def _load_rounds(folder: Path, policy) -> tuple[list, list, list]:
    """Restore the newest round into ``policy``; the samples of every round and the history.

    Staging folders of a killed round are deleted (call only while holding the claim).
    """
    import torch as th

    for stale in folder.glob(".round_*.staging-*"):
        shutil.rmtree(stale, ignore_errors=True)
    rounds = sorted(p for p in folder.glob("round_*") if p.is_dir())
    if not rounds:
        return [], [], []
    try:
        state = th.load(rounds[-1] / "state.pt", weights_only=True)
        policy.load_state_dict(state["policy"])
        policy.optimizer.load_state_dict(state["optimizer"])
        obs, acts = [], []
        for p in rounds:
            with np.load(p / "samples.npz") as z:
                obs.extend(z["obs"])
                acts.extend(z["actions"])
    except Exception as exc:  # torch and numpy raise many kinds for a damaged file
        raise FileProblem(
            f"the DAgger checkpoint {str(rounds[-1])!r} does not load: {exc}"
        ) from None
    history = read_json(rounds[-1] / "history.json", "a DAgger round's history", ("history",))
    return obs, acts, history["history"]


@dataclass(frozen=True)
class LabelJob:
    """The task of a DAgger episode and the student's architecture."""

    task: Task
    net_arch: tuple[int, ...]


def _weights(policy) -> dict:
    """The student's weights, detached copies on the CPU (what a label task rebuilds it from)."""
    return {k: v.detach().cpu().clone() for k, v in policy.state_dict().items()}


def label_episode(job: LabelJob, weights: dict | None, seed: int):
    """One DAgger episode: the student with ``weights`` acts (the expert when None); every
    visited state is labelled with the NMPC's action.

    A pure function of its arguments, so it runs here or as a Ray task alike. Returns the
    observations ``(T, n_obs)``, labels ``(T, n_act)``, the return and whether it fell.
    """
    env = job.task.make("grf", expert_labels=True)
    student = None
    if weights is not None:  # (round 0, the expert acting, needs no torch)
        import torch as th

        from so3loco.policies.student import make_student

        with th.random.fork_rng():  # make_student seeds torch: keep the caller's stream
            student = make_student(env.observation_space, env.action_space, job.net_arch)
        student.load_state_dict(weights)
    obs_list, act_list, ret, fell = [], [], 0.0, False
    obs, info = env.reset(seed=seed)
    for _ in range(env.spec.max_episode_steps):
        expert = info["expert_action"]
        obs_list.append(obs)
        act_list.append(expert)
        action = expert if student is None else student.predict(obs, deterministic=True)[0]
        obs, reward, term, trunc, info = env.step(action)
        ret += float(reward)
        if term or trunc:
            fell = bool(term)
            break
    env.close()
    return np.array(obs_list), np.array(act_list), ret, fell


def train_dagger(
    cfg: DaggerConfig,
    progress: bool = True,
    overwrite: bool = False,
    resume: bool = False,
    ray: str | None = None,
):
    """Run DAgger; saves ``out/student.zip`` and ``out/train.json``; returns the policy.

    Each round ends with a checkpoint (``rounds/round_NNN``). The run folder is claimed
    (:func:`~so3loco.train.rundir.claim`); ``resume=True`` continues a killed or finished run
    from its newest round, with its settings, until ``cfg.rounds`` rounds: the student is the
    same, bit for bit, as an uninterrupted run's (a test checks it). ``train.json`` is
    written last, with the student's SHA-256. ``ray``: each round's episodes as Ray tasks
    (:func:`~so3loco.train.episodes.map_seeds`); the student is the same as without.
    """
    from so3loco.policies.student import fit_bc, make_student

    out = Path(cfg.out)
    products = (STUDENT, META, RUN, ROUNDS)
    flags = "--overwrite (start again) or --resume (continue from its newest round)"
    with claim(out, products, overwrite=overwrite, resume=resume, flags=flags):
        env = make_env(
            cfg.env_id,
            "grf",
            cfg.gait,
            cfg.speed,
            cfg.push,
            cfg.seconds,
            dict(cfg.env_kwargs),
            expert_labels=True,
        )
        policy = make_student(
            env.observation_space, env.action_space, cfg.net_arch, cfg.lr, cfg.seed
        )
        obs_data, act_data, history = [], [], []
        if resume:
            check_resumable(out, cfg, "rounds")
            obs_data, act_data, history = _load_rounds(out / ROUNDS, policy)
            if len(history) >= cfg.rounds and (out / META).exists():
                env.close()
                raise ValueError(
                    f"the run in {str(out)!r} has trained {len(history)} rounds already; ask "
                    f"for more with --rounds"
                )
        else:
            write_json(out / RUN, {"config": config_json(cfg)})
        steps = env.spec.max_episode_steps
        bar = tqdm(
            total=cfg.rounds * cfg.episodes_per_round * steps,
            initial=len(history) * cfg.episodes_per_round * steps,
            desc="dagger",
            unit="step",
            disable=not progress,
        )
        t_start = time.perf_counter() - (history[-1]["wall_s"] if history else 0.0)
        task = Task(cfg.env_id, cfg.gait, cfg.speed, cfg.push, cfg.seconds, cfg.env_kwargs)
        job = LabelJob(task, cfg.net_arch)
        for r in range(len(history), cfg.rounds):
            first_new = len(obs_data)
            weights = None if r == 0 else _weights(policy)
            seeds = [cfg.seed + 1000 * r + ep for ep in range(cfg.episodes_per_round)]
            if ray is None:
                episodes = []
                for seed in seeds:
                    episodes.append(label_episode(job, weights, seed))
                    bar.update(steps)
            else:
                episodes = map_seeds(label_episode, (job, weights), seeds, ray, progress, "labels")
                bar.update(steps * len(seeds))
            for ep_obs, ep_acts, _, _ in episodes:
                obs_data.extend(ep_obs)
                act_data.extend(ep_acts)
            returns = [ret for _, _, ret, _ in episodes]
            falls = sum(fell for _, _, _, fell in episodes)
            losses = fit_bc(
                policy,
                np.array(obs_data),
                np.array(act_data),
                cfg.epochs,
                cfg.batch_size,
                cfg.seed + r,
            )
            history.append(
                {
                    "round": r,
                    "samples": len(obs_data),
                    "rollout_return": float(np.mean(returns)),
                    "rollout_falls": falls,
                    "final_loss": losses[-1],
                    "wall_s": time.perf_counter() - t_start,
                }
            )
            _save_round(
                out / ROUNDS,
                r,
                policy,
                np.array(obs_data[first_new:]),
                np.array(act_data[first_new:]),
                history,
            )
            bar.set_postfix(round=r, loss=f"{losses[-1]:.3f}", ret=f"{np.mean(returns):.0f}")
        bar.close()
        env.close()
        _warn_if_falling(history, cfg.episodes_per_round)
        save_student(policy, out / STUDENT)
        write_json(
            out / META,
            {
                "config": config_json(cfg),
                "history": history,
                "files": {STUDENT: file_sha256(out / STUDENT)},
            },
        )
    return policy


def _warn_if_falling(history: list[dict], episodes: int) -> None:
    """Say so on stderr when the last round's rollouts (the student of the round before)
    fell: a budget too small to learn the task ends with a warning, not a silent student."""
    last = history[-1] if history else None
    if last is None or last["round"] == 0 or not last["rollout_falls"]:
        return
    print(
        f"so3loco: warning: the student of round {last['round'] - 1} fell in "
        f"{last['rollout_falls']} of the {episodes} episodes it rolled out in round "
        f"{last['round']}: the budget may be too small to learn this task (more --rounds or "
        f"--episodes); `so3loco eval` measures the final student",
        file=sys.stderr,
    )


def train_bc_from_dataset(
    dataset: str,
    env_id: str,
    out: str | Path,
    epochs: int = 30,
    seed: int = 0,
    overwrite: bool = False,
):
    """BC on a recorded Minari dataset; saves ``out/student.zip`` and ``out/train.json``."""
    from so3loco.policies.student import fit_bc, make_student

    from .dataset import load_dataset_arrays

    out = Path(out)
    with claim(out, (STUDENT, META), overwrite=overwrite):
        env = make_env(env_id, "grf")
        obs, acts = load_dataset_arrays(dataset, env.spec.id)
        if obs.shape[1:] != env.observation_space.shape or (
            acts.shape[1:] != env.action_space.shape
        ):
            raise ValueError(
                f"dataset {dataset!r} has observations {obs.shape[1:]} and actions "
                f"{acts.shape[1:]}; {env.spec.id} in grf mode has "
                f"{env.observation_space.shape} and {env.action_space.shape}"
            )
        policy = make_student(env.observation_space, env.action_space, seed=seed)
        env.close()
        losses = fit_bc(policy, obs, acts, epochs=epochs, seed=seed)
        save_student(policy, out / STUDENT)
        write_json(
            out / META,
            {
                "dataset": dataset,
                "samples": len(obs),
                "losses": losses,
                "files": {STUDENT: file_sha256(out / STUDENT)},
            },
        )
    return policy
