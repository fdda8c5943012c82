"""The observation vector: named blocks, where each sits, and the vector built from them.

A flat float32 vector of blocks; ``env.unwrapped.obs_layout`` maps each block's name to its
slice. The base blocks are always there, in this order:

| block          | size     | meaning                                                    |
|----------------|----------|------------------------------------------------------------|
| orientation    | 9        | Sᵀ R, row-major (body orientation in the surface frame)    |
| ang_vel        | 3        | body-frame angular velocity w (rad/s)                      |
| lin_vel        | 3        | body-frame COM velocity Rᵀ v (m/s)                         |
| height         | 1        | COM distance to the surface (m)                            |
| command        | 3        | (v_x, v_y, yaw rate)                                       |
| orient_error   | 3        | Log(R_dᵀ R) (rad)                                          |
| pos_error      | 3        | Rᵀ (p − p_d) (m)                                           |
| feet           | 3 n_legs | feet relative to the COM, body frame (m)                   |
| contact        | n_legs   | 1 in stance, 0 in swing                                    |
| phase          | 2        | sin, cos of the gait phase                                 |

The optional blocks (``obs_blocks=`` of the env) follow, in the order asked for:

* ``"joints"`` (articulated ids), 6 n_legs: the joint angles (rad), leg by leg (abduction,
  hip, knee), then their velocities (rad/s).
* ``"last_action"``, 3 n_legs: the action of the previous step (zeros after a reset).

Every entry is clipped to ±:data:`OBS_BOUND`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["OBS_BOUND", "OPTIONAL_BLOCKS", "obs_layout", "check_blocks", "observe"]

OBS_BOUND = 1e3
"""Observations are clipped to this (never reached while upright)."""

OPTIONAL_BLOCKS = ("joints", "last_action")
"""The blocks ``obs_blocks=`` may add (module docstring)."""


def _sizes(n_legs: int, blocks: tuple[str, ...]) -> list[tuple[str, int]]:
    sizes = [
        ("orientation", 9),
        ("ang_vel", 3),
        ("lin_vel", 3),
        ("height", 1),
        ("command", 3),
        ("orient_error", 3),
        ("pos_error", 3),
        ("feet", 3 * n_legs),
        ("contact", n_legs),
        ("phase", 2),
    ]
    extra = {"joints": 6 * n_legs, "last_action": 3 * n_legs}
    return sizes + [(name, extra[name]) for name in blocks]


def obs_layout(n_legs: int, blocks: tuple[str, ...] = ()) -> dict[str, slice]:
    """Each block's slice of the vector: the base blocks, then ``blocks``."""
    layout, start = {}, 0
    for name, size in _sizes(n_legs, blocks):
        layout[name] = slice(start, start + size)
        start += size
    return layout


def check_blocks(blocks, fidelity: str) -> tuple[str, ...]:
    """``obs_blocks`` as a tuple of distinct names of :data:`OPTIONAL_BLOCKS`
    (``TypeError``/``ValueError`` naming what is wrong); ``"joints"`` needs joints."""
    if isinstance(blocks, str) or not isinstance(blocks, (tuple, list)):
        raise TypeError(
            f"obs_blocks must be a tuple of block names from {list(OPTIONAL_BLOCKS)}, "
            f"got {blocks!r}"
        )
    blocks = tuple(blocks)
    for name in blocks:
        if name not in OPTIONAL_BLOCKS:
            raise ValueError(f"unknown obs block {name!r}; valid: {list(OPTIONAL_BLOCKS)}")
    if len(set(blocks)) != len(blocks):
        raise ValueError(f"obs_blocks names a block twice: {blocks!r}")
    if "joints" in blocks and fidelity != "articulated":
        raise ValueError(
            "obs block 'joints' needs an articulated id (fidelity='articulated'); the "
            f"{fidelity!r} fidelity has no joints"
        )
    return blocks


def observe(
    layout: dict[str, slice],
    values: dict[str, np.ndarray],
    noise_std: float = 0.0,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """The float32 vector with ``values[name]`` in each block of ``layout``, plus Gaussian
    noise of ``noise_std`` (drawn from ``rng``), clipped to ±:data:`OBS_BOUND`."""
    size = max(s.stop for s in layout.values())
    obs = np.zeros(size, dtype=np.float64)
    for name, where in layout.items():
        obs[where] = values[name]
    if noise_std > 0:
        obs += rng.normal(0.0, noise_std, obs.shape)
    return np.clip(obs, -OBS_BOUND, OBS_BOUND).astype(np.float32)
