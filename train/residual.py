"""Residual RL on top of the NMPC with stable-baselines3 (PPO or SAC).

The env runs in ``action_mode="residual"`` (see :mod:`so3loco.policies.residual`), wrapped
in a ``SubprocVecEnv`` (one process per core by default) and ``VecNormalize`` (observations
only; the statistics are saved beside the model). Tensorboard logs, checkpoints and a tqdm
progress bar come with it.
"""

from __future__ import annotations

import importlib
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .io import write_json
from .rollout import resolve_env_id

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
    seed: int = 0
    checkpoint_every: int = 50_000
    out: str = "runs/residual"

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"unknown algorithm {self.algo!r}; valid: {list(ALGOS)}")
        if self.action_mode not in ("residual", "grf"):
            raise ValueError(f"unknown action_mode {self.action_mode!r}; valid: residual, grf")


def _env_kwargs(cfg: ResidualConfig) -> dict:
    kwargs = dict(
        action_mode=cfg.action_mode,
        gait=cfg.gait,
        max_episode_steps=int(round(cfg.seconds / 0.025)),
    )
    if cfg.speed is not None:
        kwargs["command"] = (cfg.speed, 0.0, 0.0)
    if cfg.push:
        kwargs["push_force"] = (0.0, cfg.push)
    kwargs.update(dict(cfg.env_kwargs))
    return kwargs


def _progress_callback(total: int, progress: bool):
    from stable_baselines3.common.callbacks import BaseCallback

    class Progress(BaseCallback):
        def _on_training_start(self) -> None:
            self.bar = tqdm(total=total, desc="residual", unit="step", disable=not progress)

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    return Progress()


def train_residual(cfg: ResidualConfig, progress: bool = True):
    """Train; saves ``out/model.zip``, ``out/vecnormalize.pkl`` and ``out/train.json``."""
    import gymnasium as gym
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    import so3loco.envs  # noqa: F401

    env_id = resolve_env_id(cfg.env_id)
    kwargs = _env_kwargs(cfg)
    steps = kwargs.pop("max_episode_steps")

    def make():
        importlib.import_module("so3loco.envs")  # a fresh worker process registers the ids
        return gym.make(env_id, max_episode_steps=steps, **kwargs)

    vec_cls = SubprocVecEnv if cfg.n_envs > 1 else DummyVecEnv
    venv = make_vec_env(make, n_envs=cfg.n_envs, seed=cfg.seed, vec_env_cls=vec_cls)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, clip_obs=10.0)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    common = dict(verbose=0, seed=cfg.seed, tensorboard_log=str(out / "tb"), device="cpu")
    if cfg.algo == "ppo":
        model = PPO(
            "MlpPolicy",
            venv,
            n_steps=1024,
            batch_size=256,
            learning_rate=3e-4,
            policy_kwargs=dict(log_std_init=-1.0, net_arch=[128, 128]),
            **common,
        )
    else:
        model = SAC(
            "MlpPolicy",
            venv,
            learning_starts=1000,
            buffer_size=200_000,
            policy_kwargs=dict(net_arch=[128, 128]),
            **common,
        )
    callbacks = CallbackList(
        [
            CheckpointCallback(
                max(cfg.checkpoint_every // cfg.n_envs, 1),
                str(out / "checkpoints"),
                save_vecnormalize=True,
            ),
            _progress_callback(cfg.timesteps, progress),
        ]
    )
    t0 = time.perf_counter()
    model.learn(total_timesteps=cfg.timesteps, callback=callbacks)
    wall = time.perf_counter() - t0
    model.save(str(out / "model.zip"))
    venv.save(str(out / "vecnormalize.pkl"))
    venv.close()
    write_json(
        out / "train.json",
        {
            "config": json.loads(json.dumps(asdict(cfg))),
            # SB3 trains whole rollouts: the steps taken, which can pass the request
            "timesteps": int(model.num_timesteps),
            "timesteps_requested": cfg.timesteps,
            "wall_s": wall,
        },
    )
    return model


def load_residual(path: str | Path, env):
    """A policy function ``act(obs, info)`` from a saved run directory, for ``env``."""
    import pickle

    from stable_baselines3 import PPO, SAC

    path = Path(path)
    meta = json.loads((path / "train.json").read_text())
    algo = {"ppo": PPO, "sac": SAC}[meta["config"]["algo"]]
    model = algo.load(str(path / "model.zip"), device="cpu")
    with open(path / "vecnormalize.pkl", "rb") as fh:
        norm = pickle.load(fh)
    mean, var, clip = norm.obs_rms.mean, norm.obs_rms.var, norm.clip_obs
    eps = norm.epsilon

    def act(obs, info):
        o = np.clip((obs - mean) / np.sqrt(var + eps), -clip, clip)
        action, _ = model.predict(o.astype(np.float32), deterministic=True)
        return action

    return act, meta
