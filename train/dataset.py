"""Expert rollouts as a Minari dataset (``so3loco rollout ... --dataset NAME``).

The env runs in ``"grf"`` mode acting with the NMPC's own label, so the recorded actions are
the expert's in the action space students learn. Each step's info holds the NMPC statistics
(``mpc_solve_ms``, ``mpc_iterations``, ``mpc_fallback``). Writing is atomic: the dataset is
built under a temporary folder beside Minari's datasets folder and renamed into place, so an
interrupted run leaves nothing that loads.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .rollout import make_env

__all__ = ["record_dataset", "datasets_root"]


def _flat(info: dict) -> dict:
    """Fixed info keys every step, as Minari needs: the expert's solve of the next action."""
    mpc = info.get("expert_mpc", {})
    return {
        "mpc_solve_ms": float(mpc.get("solve_ms", np.nan)),
        "mpc_iterations": int(mpc.get("iterations", 0)),
        "mpc_fallback": int(bool(mpc.get("fallback", False))),
    }


def datasets_root() -> Path:
    from minari.storage.datasets_root_dir import get_dataset_path

    return Path(get_dataset_path())


def record_dataset(
    name: str,
    env_id: str,
    gait=None,
    speed=None,
    push=None,
    episodes=1,
    seconds=10.0,
    seed=0,
    progress=True,
    env_kwargs: dict | None = None,
) -> Path:
    """Record ``episodes`` expert episodes as Minari dataset ``name``; returns its folder."""
    import minari
    from minari.data_collector.episode_buffer import EpisodeBuffer

    env = make_env(env_id, "grf", gait, speed, push, seconds, env_kwargs, expert_labels=True)
    root = datasets_root()
    root.mkdir(parents=True, exist_ok=True)
    final = root / name
    if final.exists():
        raise ValueError(f"dataset {name!r} already exists at {final}; pick another name")
    buffers = []
    steps = env.spec.max_episode_steps
    for ep in tqdm(range(episodes), desc="dataset", disable=not progress):
        obs, info = env.reset(seed=seed + ep)
        observations, actions, rewards, terms, truncs = [obs], [], [], [], []
        infos = {k: [v] for k, v in _flat(info).items()}
        for _ in range(steps):
            action = info["expert_action"]
            obs, reward, term, trunc, info = env.step(action)
            observations.append(obs)
            actions.append(action)
            rewards.append(float(reward))
            terms.append(bool(term))
            truncs.append(bool(trunc) or (len(actions) == steps and not term))
            for k, v in _flat(info).items():
                infos[k].append(v)
            if term or trunc:
                break
        buffers.append(
            EpisodeBuffer(
                id=ep,
                seed=seed + ep,
                observations=np.array(observations),
                actions=np.array(actions),
                rewards=rewards,
                terminations=terms,
                truncations=truncs,
                infos={k: np.array(v) for k, v in infos.items()},
            )
        )
    staging = Path(tempfile.mkdtemp(dir=root, prefix=".staging-"))
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(staging)
    try:
        minari.create_dataset_from_buffers(
            dataset_id=name,
            buffer=buffers,
            env=env.spec,
            algorithm_name="so3loco NMPC expert",
            author="so3loco",
            description=f"NMPC expert on {env_id}",
            action_space=env.action_space,
            observation_space=env.observation_space,
        )
        final.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staging / name, final)
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old
        shutil.rmtree(staging, ignore_errors=True)
        env.close()
    return final


def load_dataset_arrays(name: str) -> tuple[np.ndarray, np.ndarray]:
    """All (observation, action) pairs of a recorded dataset."""
    import minari

    if not (datasets_root() / name).is_dir():
        raise ValueError(
            f"no Minari dataset {name!r} under {datasets_root()}; record one with "
            f"`so3loco rollout ENV --dataset {name}`"
        )
    ds = minari.load_dataset(name)
    obs, acts = [], []
    for ep in ds.iterate_episodes():
        obs.append(ep.observations[:-1])
        acts.append(ep.actions)
    return np.concatenate(obs), np.concatenate(acts)
