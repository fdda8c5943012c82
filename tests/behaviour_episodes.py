"""A fixed set of short expert episodes whose steps, returns and final observations are held
equal across refactors (``tests/test_behaviour.py``).

``python -m tests.behaviour_episodes`` (from the repository root) records them into
``tests/data/behaviour_episodes.npz``; that file was recorded once, on the code before the
compiled kernels became the only implementation, and is not regenerated to make a test pass.
Two entries were re-recorded, by design and each alone (``python -m tests.behaviour_episodes
NAME`` records only NAME): ``articulated_rough``, when the planner over a relief changed on
purpose (issue 25: the body's reference follows the ground under the hips and the swing apex
is found where the foot is; its rewards moved by up to 9e-4; again in session 15, when the
swing track's ends were put on the ground under a sunk foot: by up to 8.8e-4; and in
session 16, when the swing's sole came to clear the relief by ``SOLE_MARGIN``: by up to
0.017), and
``srb_backflip``, when a
maneuver's reference came to stand over where the body lands after a flight (issue 26:
``ManeuverRun.land_at``; its rewards moved from the touch-down on, by up to 0.028). The flat
SRB walking episodes are the original recording (``tests/test_planner.py`` checks that no
terrain code runs on flat ground). The three articulated episodes (``articulated_trot_push``,
``articulated_tripod``, ``articulated_rough``) were re-recorded together in session 40 (issue
35), when the generated legs' standing COM was put at the planned point (one of the two
fixes of the biped that walked backwards; these robots keep the commanded foothold rule):
rewards moved by up to 0.013, 0.023 and 0.006, returns by -0.10, +0.003 and +0.03 of 78.4,
64.1 and 61.3.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

import so3loco  # noqa: F401  (registers the ids)
from so3loco.controller import NMPCConfig

RECORDING = Path(__file__).resolve().parent / "data" / "behaviour_episodes.npz"

# name -> (id, gym.make arguments, steps, seed)
EPISODES: dict[str, tuple[str, dict, int, int]] = {
    "srb_trot_push": (
        "so3loco/QuadrupedSRB-v0",
        dict(command=(1.0, 0.0, 0.0), push_force=(20.0, 80.0), push_interval=0.5),
        80,
        3,
    ),
    "articulated_trot_push": (
        "so3loco/Quadruped-v0",
        dict(command=(1.0, 0.0, 0.0), push_force=(20.0, 60.0), push_interval=0.5),
        40,
        4,
    ),
    "srb_turn": (
        "so3loco/QuadrupedSRB-v0",
        dict(command=(0.5, 0.1, 0.6), yaw_rate_range=(-0.6, 0.6)),
        80,
        5,
    ),
    "srb_wall": ("so3loco/QuadrupedWallSRB-v0", dict(command=(0.3, 0.0, 0.0)), 80, 6),
    "srb_tripod": ("so3loco/TripodSRB-v0", dict(command=(0.4, 0.0, 0.0)), 80, 7),
    "articulated_tripod": ("so3loco/Tripod-v0", dict(command=(0.4, 0.0, 0.0)), 30, 8),
    "srb_backflip": ("so3loco/QuadrupedBackflipSRB-v0", dict(), 100, 9),
    "srb_convex_mpc": (
        "so3loco/QuadrupedSRB-v0",
        dict(command=(1.0, 0.0, 0.3), controller="convex_mpc"),
        60,
        10,
    ),
    "srb_osqp": (
        "so3loco/QuadrupedSRB-v0",
        dict(command=(0.8, 0.0, 0.0), controller_config=NMPCConfig(backend="osqp")),
        30,
        11,
    ),
    "articulated_rough": (
        "so3loco/Quadruped-v0",
        dict(command=(0.6, 0.0, 0.0), terrain="rough", terrain_level=3),
        30,
        12,
    ),
}


def run(name: str) -> dict[str, np.ndarray]:
    """One episode with the expert (the residual mode's zero action): per-step rewards, the
    final observation and the number of steps taken before the end or the step cap."""
    env_id, kwargs, steps, seed = EPISODES[name]
    env = gym.make(env_id, action_mode="residual", **kwargs)
    try:
        obs, _ = env.reset(seed=seed)
        action = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
        rewards = []
        for _ in range(steps):
            obs, reward, terminated, truncated, _ = env.step(action)
            rewards.append(reward)
            if terminated or truncated:
                break
        return {"rewards": np.array(rewards), "obs": np.asarray(obs, dtype=float)}
    finally:
        env.close()


def record(names: list[str] | None = None) -> None:
    """Record every episode, or only ``names`` (the others keep their recording)."""
    unknown = sorted(set(names or ()) - set(EPISODES))
    if unknown:
        raise SystemExit(f"unknown episodes {unknown}; valid: {sorted(EPISODES)}")
    out = {}
    if names:
        with np.load(RECORDING) as kept:
            out = {key: kept[key] for key in kept.files}
    for name in names or EPISODES:
        result = run(name)
        for key, value in result.items():
            out[f"{name}/{key}"] = value
        print(f"{name}: {len(result['rewards'])} steps, return {result['rewards'].sum():.6f}")
    RECORDING.parent.mkdir(parents=True, exist_ok=True)
    tmp = RECORDING.with_suffix(".partial.npz")
    np.savez(tmp, **out)
    tmp.replace(RECORDING)


if __name__ == "__main__":
    import sys

    record(sys.argv[1:])
