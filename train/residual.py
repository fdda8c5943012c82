"""Residual RL on top of the NMPC with stable-baselines3 (PPO or SAC).

The env runs in ``action_mode="residual"`` (see :mod:`so3loco.policies.residual`): ``n_envs``
of them in the native vector env (:mod:`so3loco.envs.vectorized.vector`, one worker process per
core by default) through SB3's ``VecEnv`` interface (:mod:`so3loco.train.sb3_vec`), wrapped in
``VecNormalize`` (observations and rewards; the statistics are saved beside the model).
Tensorboard logs, checkpoints and a tqdm progress bar come with it.

Files of a run folder: ``run.json`` (its settings, written first), ``checkpoints/step_*``
(:mod:`so3loco.train.checkpoints`), then, when training ends, ``model.zip``,
``vecnormalize.pkl`` and last ``train.json`` with both files' SHA-256. A killed run leaves
complete checkpoints and no ``train.json``; ``resume=True`` continues it from the newest.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .checkpoints import (
    REPLAY_BUFFER,
    checkpoint_callback,
    checkpoints_newest_first,
    latest_checkpoint,
    save_checkpoint,
)
from .io import FileProblem, atomic_write, file_sha256, read_json, write_json
from .machine import spin_seconds, torch_threads, torch_threads_beside
from .rollout import Task
from .run_files import (
    META,
    MODEL,
    NORMALIZATION,
    check_fits,
    load_normalization,
    load_sb3_model,
    read_meta,
)
from .rundir import RUN, check_resumable, claim, config_json

__all__ = ["ResidualConfig", "train_residual", "load_residual", "ALGOS"]

ALGOS = ("ppo", "sac")


@dataclass(frozen=True)
class ResidualConfig:
    """Settings of a residual RL run."""

    env_id: str = "QuadrupedSRB-v0"
    algo: str = "ppo"
    """"ppo" or "sac"."""
    gait: str | None = None
    speed: float | None = 1.0
    push: float | None = None
    seconds: float = 10.0
    action_mode: str = "residual"
    """"residual" (on the NMPC) or "grf" (from scratch, the baseline)."""
    env_kwargs: tuple = ()
    """Extra env kwargs as (name, value) pairs, e.g. (("mass_scale", (1.3, 1.3)),)."""
    timesteps: int = 100_000
    n_envs: int = 2
    workers: int | None = None
    """Processes the ``n_envs`` envs are stepped in (None: one per core, at most n_envs)."""
    torch_threads: int | None = None
    """torch's threads (None: the cores the env processes leave, at least 1; see
    :func:`~so3loco.train.machine.torch_threads_beside`)."""
    ppo_rollout: int = 2048
    """PPO: env steps per update, over all envs (``n_steps = ⌈ppo_rollout / n_envs⌉`` each):
    the same updates whatever the env count; 1024 per env on the README's 2-env rows."""
    seed: int = 0
    checkpoint_every: int = 50_000
    out: str = "runs/residual"

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"unknown algorithm {self.algo!r}; valid: {list(ALGOS)}")
        from so3loco.envs import ACTION_MODES

        if self.action_mode not in ACTION_MODES:
            raise ValueError(
                f"unknown action_mode {self.action_mode!r}; valid: {list(ACTION_MODES)}"
            )
        for name, optional in (("ppo_rollout", False), ("workers", True), ("torch_threads", True)):
            value = getattr(self, name)
            if optional and value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                alternative = " or None" if optional else ""
                raise ValueError(f"{name} must be an integer >= 1{alternative}, got {value!r}")

    @property
    def env_processes(self) -> int:
        """The processes the envs step in: ``workers``, or one per core (at most n_envs)."""
        if self.workers is not None:
            return self.workers
        return min(self.n_envs, os.cpu_count() or 1)

    @property
    def ppo_steps(self) -> int:
        """PPO's ``n_steps``, each env's steps per update: ``⌈ppo_rollout / n_envs⌉``."""
        return -(-self.ppo_rollout // self.n_envs)

    @property
    def threads(self) -> int:
        """torch's threads for the run: ``torch_threads``, or what the env processes leave."""
        if self.torch_threads is not None:
            return self.torch_threads
        return torch_threads_beside(self.env_processes)


def _progress_callback(total: int, progress: bool, initial: int = 0):
    from stable_baselines3.common.callbacks import BaseCallback

    class Progress(BaseCallback):
        def _on_training_start(self) -> None:
            self.bar = tqdm(
                total=total, initial=initial, desc="residual", unit="step", disable=not progress
            )

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            return True

        def _on_rollout_end(self) -> None:
            # what SB3's own logger shows each rollout: the episodes' return and length
            # (the mean over the last 100 episodes that ended, VecMonitor's buffer)
            episodes = self.model.ep_info_buffer
            if progress and episodes:
                ret = sum(e["r"] for e in episodes) / len(episodes)
                length = sum(e["l"] for e in episodes) / len(episodes)
                self.bar.write(
                    f"step {self.num_timesteps}: episode return {ret:.1f}, length {length:.0f} "
                    f"(mean of the last {len(episodes)})"
                )

        def _on_training_end(self) -> None:
            self.bar.close()

    return Progress()


def _make_vec_env(cfg: ResidualConfig):
    """``cfg.n_envs`` envs in the native vector env (``cfg.workers`` processes), as SB3's
    ``VecEnv`` with episode statistics (``VecMonitor``)."""
    from stable_baselines3.common.vec_env import VecMonitor

    from .sb3_vec import SB3VectorEnv

    task = Task(cfg.env_id, cfg.gait, cfg.speed, cfg.push, cfg.seconds, cfg.env_kwargs)
    vec = task.make_vector(
        cfg.action_mode,
        cfg.n_envs,
        cfg.env_processes,
        autoreset_mode="same_step",
        report_timing=False,
    )
    venv = SB3VectorEnv(vec)
    venv.seed(cfg.seed)
    return VecMonitor(venv)


def _new_model(cfg: ResidualConfig, venv, out: Path):
    from stable_baselines3 import PPO, SAC

    common = dict(verbose=0, seed=cfg.seed, tensorboard_log=str(out / "tb"), device="cpu")
    if cfg.algo == "ppo":
        return PPO(
            "MlpPolicy",
            venv,
            n_steps=cfg.ppo_steps,
            batch_size=256,
            learning_rate=3e-4,
            policy_kwargs=dict(log_std_init=-1.0, net_arch=[128, 128]),
            **common,
        )
    return SAC(
        "MlpPolicy",
        venv,
        learning_starts=1000,
        buffer_size=200_000,
        policy_kwargs=dict(net_arch=[128, 128]),
        **common,
    )


class _Damaged(Exception):
    """A checkpoint file that is missing or does not load (the message: its path, why)."""


def _damage(exc: Exception) -> str:
    return str(exc) if isinstance(exc, _Damaged) else f"{type(exc).__name__}: {exc}"


def _resumed_model(cfg: ResidualConfig, raw_venv, checkpoint: Path, out: Path):
    """The model and normalisation of ``checkpoint``; :class:`_Damaged` naming the file that
    is missing or does not load."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import VecNormalize

    def load(name, how):
        path = checkpoint / name
        if not path.is_file() or path.stat().st_size == 0:
            raise _Damaged(f"{path}: missing or empty")
        try:
            return how(str(path))
        except Exception as exc:
            raise _Damaged(f"{path}: {type(exc).__name__}: {exc}") from None

    algo = {"ppo": PPO, "sac": SAC}[cfg.algo]
    venv = load(NORMALIZATION, lambda p: VecNormalize.load(p, raw_venv))
    model = load(
        MODEL, lambda p: algo.load(p, env=venv, device="cpu", tensorboard_log=str(out / "tb"))
    )
    if hasattr(model, "replay_buffer") and (checkpoint / REPLAY_BUFFER).exists():
        load(REPLAY_BUFFER, model.load_replay_buffer)
    return model, venv


def train_residual(
    cfg: ResidualConfig, progress: bool = True, overwrite: bool = False, resume: bool = False
):
    """Train; saves ``out/model.zip``, ``out/vecnormalize.pkl`` and ``out/train.json``.

    The run folder is claimed (:func:`~so3loco.train.rundir.claim`): another process
    writing it, or results already in it, are refused unless ``overwrite`` (start again) or
    ``resume`` (continue the run from its newest checkpoint, with its settings, until
    ``cfg.timesteps`` in all). Checkpoints every ``cfg.checkpoint_every`` steps and at the end.
    """
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.vec_env import VecNormalize

    out = Path(cfg.out)
    products = (MODEL, NORMALIZATION, META, RUN, "checkpoints", "tb")
    flags = "--overwrite (start again) or --resume (continue from its newest checkpoint)"
    with (
        claim(out, products, overwrite=overwrite, resume=resume, flags=flags),
        torch_threads(cfg.threads),
    ):
        checkpoint = None
        if resume:
            check_resumable(out, cfg, "timesteps")
        raw = _make_vec_env(cfg)
        for candidate in checkpoints_newest_first(out / "checkpoints") if resume else []:
            try:
                model, venv = _resumed_model(cfg, raw, candidate, out)
            except Exception as exc:  # a damaged file: say which, try the next older one
                print(
                    f"so3loco: checkpoint {candidate.name} is damaged ({_damage(exc)}); "
                    f"trying an older one",
                    file=sys.stderr,
                )
                continue
            checkpoint = candidate
            if checkpoint.name != latest_checkpoint(out / "checkpoints").name:
                print(
                    f"so3loco: resuming from {checkpoint.name}, the newest intact checkpoint",
                    file=sys.stderr,
                )
            break
        if resume and checkpoint is None and (out / "checkpoints").is_dir():
            print(
                "so3loco: no intact checkpoint to resume from: training from step 0",
                file=sys.stderr,
            )
        if not resume or checkpoint is None:
            write_json(out / RUN, {"config": config_json(cfg)})
        if checkpoint is None:
            venv = VecNormalize(raw, norm_obs=True, norm_reward=True, clip_obs=10.0)
            model = _new_model(cfg, venv, out)
        done = int(model.num_timesteps)
        if done >= cfg.timesteps and (out / META).exists():
            venv.close()
            raise ValueError(
                f"the run in {str(out)!r} has trained {done} steps already; ask for more with "
                f"--timesteps"
            )
        callbacks = CallbackList(
            [
                checkpoint_callback(out / "checkpoints", max(cfg.checkpoint_every, 1)),
                _progress_callback(cfg.timesteps, progress, done),
            ]
        )
        spin_before = spin_seconds(repeats=1)
        t0 = time.perf_counter()
        model.learn(
            total_timesteps=max(cfg.timesteps - done, 0),
            callback=callbacks,
            reset_num_timesteps=checkpoint is None,
        )
        wall = time.perf_counter() - t0
        spin = [spin_before, spin_seconds(repeats=1)]
        save_checkpoint(out / "checkpoints", model, venv)
        atomic_write(out / MODEL, lambda tmp: model.save(tmp))
        atomic_write(out / NORMALIZATION, lambda tmp: venv.save(tmp))
        venv.close()
        resumed_meta = checkpoint is not None and (out / META).exists()
        previous = read_json(out / META, META) if resumed_meta else {}
        write_json(
            out / META,
            {
                "config": config_json(cfg),
                # SB3 trains whole rollouts: the steps taken, which can pass the request
                "timesteps": int(model.num_timesteps),
                "timesteps_requested": cfg.timesteps,
                "wall_s": wall + float(previous.get("wall_s", 0.0)),
                "torch_threads": cfg.threads,
                "machine_spin_s": spin,  # the machine's speed around wall_s (machine.py)
                "resumed_from": None if checkpoint is None else checkpoint.name,
                "files": {name: file_sha256(out / name) for name in (MODEL, NORMALIZATION)},
            },
        )
    return model


def load_residual(path: str | Path, env, meta: dict | None = None):
    """A policy function ``act(obs, info)`` from a saved run directory, for ``env``.

    Each file is checked first (:mod:`so3loco.train.run_files`): a missing, truncated or
    foreign file, or one from another run than its ``train.json``, is a ``FileProblem``.
    ``meta``: the run's ``train.json`` when the caller has read (and checked) it already.
    """
    from stable_baselines3 import PPO, SAC

    path = Path(path)
    if meta is None:
        meta = read_meta(path, ("config", "timesteps", "wall_s"))
    algo_name = meta["config"].get("algo")
    if algo_name not in ALGOS:
        raise FileProblem(
            f"{str(path / META)!r} names the algorithm {algo_name!r}; valid: {list(ALGOS)}"
        )
    model = load_sb3_model(path / MODEL, {"ppo": PPO, "sac": SAC}[algo_name])
    norm = load_normalization(path / NORMALIZATION, env.observation_space.shape)
    check_fits(path / MODEL, model, env)
    mean, var, clip = norm.obs_rms.mean, norm.obs_rms.var, norm.clip_obs
    eps = norm.epsilon

    def act(obs, info):
        o = np.clip((obs - mean) / np.sqrt(var + eps), -clip, clip)
        action, _ = model.predict(o.astype(np.float32), deterministic=True)
        return action

    return act, meta
