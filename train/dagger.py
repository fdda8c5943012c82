"""DAgger (and BC, its first round) with the env's NMPC labels, on an SB3 student policy.

Round 0 rolls out the expert itself (``β = 1``): behaviour cloning. Each later round rolls
out the current student, labels every visited state with the NMPC's action
(``info["expert_action"]``, ``expert_labels=True``), adds the pairs to the dataset and refits
the student on all of it (Ross et al., 2011, with β = 0 after round 0).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .io import write_json
from .rollout import make_env

__all__ = ["DaggerConfig", "train_dagger"]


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
    epochs: int = 30
    batch_size: int = 256
    lr: float = 1e-3
    net_arch: tuple[int, ...] = (64, 64)
    """Student hidden layer sizes (tanh)."""
    seed: int = 0
    out: str = "runs/dagger"


def train_dagger(cfg: DaggerConfig, progress: bool = True):
    """Run DAgger; saves ``out/student.zip`` and ``out/train.json``; returns the policy."""
    from so3loco.policies.student import fit_bc, make_student, save_student

    env = make_env(
        cfg.env_id, "grf", cfg.gait, cfg.speed, cfg.push, cfg.seconds, expert_labels=True
    )
    policy = make_student(env.observation_space, env.action_space, cfg.net_arch, cfg.lr, cfg.seed)
    obs_data, act_data, history = [], [], []
    steps = env.spec.max_episode_steps
    bar = tqdm(
        total=cfg.rounds * cfg.episodes_per_round * steps,
        desc="dagger",
        unit="step",
        disable=not progress,
    )
    t_start = time.perf_counter()
    for r in range(cfg.rounds):
        returns, falls = [], 0
        for ep in range(cfg.episodes_per_round):
            obs, info = env.reset(seed=cfg.seed + 1000 * r + ep)
            ret = 0.0
            for _ in range(steps):
                expert = info["expert_action"]
                obs_data.append(obs)
                act_data.append(expert)
                if r == 0:
                    action = expert
                else:
                    action, _ = policy.predict(obs, deterministic=True)
                obs, reward, term, trunc, info = env.step(action)
                ret += reward
                bar.update(1)
                if term or trunc:
                    falls += bool(term)
                    break
            returns.append(ret)
        losses = fit_bc(
            policy, np.array(obs_data), np.array(act_data), cfg.epochs, cfg.batch_size, cfg.seed + r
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
        bar.set_postfix(round=r, loss=f"{losses[-1]:.3f}", ret=f"{np.mean(returns):.0f}")
    bar.close()
    env.close()
    out = Path(cfg.out)
    save_student(policy, out / "student.zip")
    write_json(
        out / "train.json", {"config": json.loads(json.dumps(asdict(cfg))), "history": history}
    )
    return policy
