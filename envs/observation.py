"""The observation vector: named blocks, where each sits, and the vector built from them.

A flat float32 vector of blocks; ``env.unwrapped.obs_layout`` maps each block's name to its
slice. The base blocks are always there, in this order:

| block          | size     | meaning                                                    |
|----------------|----------|------------------------------------------------------------|
| orientation    | 9        | Sᵀ R, row-major (body orientation in the surface frame)    |
| ang_vel        | 3        | body-frame angular velocity w (rad/s)                      |
| lin_vel        | 3        | body-frame COM velocity Rᵀ v (m/s)                         |
| height         | 1        | COM height above the ground under it (surface or terrain, m) |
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
* ``"height_scan"``, 77: the COM's height above the terrain (m) at 11 × 7 points around the
  body, x from −0.5 to 0.5 m and y from −0.3 to 0.3 m every 0.1 m in the body's heading
  frame (its x axis on the surface plane, the normal up), x-major (:func:`height_scan`). On
  flat ground every entry is the ``height`` block.

Every entry is clipped to ±:data:`OBS_BOUND`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "OBS_BOUND",
    "OPTIONAL_BLOCKS",
    "SCAN_POINTS",
    "obs_layout",
    "check_blocks",
    "STATE_BLOCKS",
    "block_starts",
    "state_blocks_into",
    "finish_observation",
    "height_scan",
]

OBS_BOUND = 1e3
"""Observations are clipped to this (never reached while upright)."""

SCAN_POINTS = np.array(
    [(x, y, 0.0) for x in np.linspace(-0.5, 0.5, 11) for y in np.linspace(-0.3, 0.3, 7)]
)
"""The height scan's points in the heading frame (m), ``(77, 3)``, x-major."""

OPTIONAL_BLOCKS = ("joints", "last_action", "height_scan")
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
    extra = {"joints": 6 * n_legs, "last_action": 3 * n_legs, "height_scan": len(SCAN_POINTS)}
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


STATE_BLOCKS = (
    "orientation",
    "ang_vel",
    "lin_vel",
    "height",
    "orient_error",
    "pos_error",
    "feet",
    "contact",
    "phase",
)
"""The base blocks of the state (all but ``"command"``), as :func:`state_blocks_into` writes
them, in the order of its ``starts``."""


def block_starts(layout: dict[str, slice]) -> np.ndarray:
    """Where each of :data:`STATE_BLOCKS` starts in an :func:`obs_layout`, ``(9,)`` int64."""
    return np.array([layout[name].start for name in STATE_BLOCKS], dtype=np.int64)


@njit(cache=True, nogil=True, inline="always")
def state_blocks_into(R, w, p, v, S, err, p_d, feet, contact, phase, h, starts, obs):
    """The base blocks of the state ``(R, w, p, v)`` but ``"command"`` (module docstring's
    table) into the float64 buffer ``obs`` at ``starts`` (:func:`block_starts`).

    ``S (3, 3)`` the surface frame; ``err`` = Log(R_dᵀ R); ``p_d`` the reference point;
    ``feet (n, 3)`` world; ``contact (n,)``; ``phase`` the gait phase (rad); ``h`` the COM's
    height above the ground under it.
    """
    o_R, o_w, o_v, o_h, o_err, o_p, o_feet, o_c, o_phase = starts
    for r in range(3):
        for c in range(3):
            obs[o_R + 3 * r + c] = S[0, r] * R[0, c] + S[1, r] * R[1, c] + S[2, r] * R[2, c]
    for k in range(3):
        obs[o_w + k] = w[k]
        obs[o_v + k] = R[0, k] * v[0] + R[1, k] * v[1] + R[2, k] * v[2]
        obs[o_err + k] = err[k]
        obs[o_p + k] = (
            R[0, k] * (p[0] - p_d[0]) + R[1, k] * (p[1] - p_d[1]) + R[2, k] * (p[2] - p_d[2])
        )
    obs[o_h] = h
    for i in range(feet.shape[0]):
        d0, d1, d2 = feet[i, 0] - p[0], feet[i, 1] - p[1], feet[i, 2] - p[2]
        for k in range(3):
            obs[o_feet + 3 * i + k] = d0 * R[0, k] + d1 * R[1, k] + d2 * R[2, k]
        obs[o_c + i] = 1.0 if contact[i] else 0.0
    obs[o_phase] = math.sin(phase)
    obs[o_phase + 1] = math.cos(phase)


def finish_observation(
    obs: np.ndarray, noise_std: float = 0.0, rng: np.random.Generator | None = None
) -> np.ndarray:
    """The float32 observation of the float64 vector ``obs`` (changed in place): Gaussian
    noise of ``noise_std`` drawn from ``rng``, then clipped to ±:data:`OBS_BOUND`."""
    if noise_std > 0:
        obs += rng.normal(0.0, noise_std, obs.shape)
    np.minimum(obs, OBS_BOUND, out=obs)
    np.maximum(obs, -OBS_BOUND, out=obs)
    return obs.astype(np.float32)


def height_scan(terrain, R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The ``"height_scan"`` block ``(77,)``: ``n·(p − o) − e(q_j)`` at the points
    ``q_j = p + H s_j`` of :data:`SCAN_POINTS` (module docstring), with ``H = [h₁ h₂ n]`` the
    heading frame: ``h₁`` the body's x axis with its normal part removed, ``h₂ = n × h₁``.
    """
    n = terrain.surface.normal
    h1 = R[:, 0] - (R[:, 0] @ n) * n
    norm = np.linalg.norm(h1)
    # a body pointing along the normal (mid-flip) has no heading: the surface's t₁ stands in
    h1 = h1 / norm if norm > 1e-6 else terrain.surface.frame[:, 0]
    H = np.stack([h1, np.cross(n, h1), n], axis=1)
    points = p + SCAN_POINTS @ H.T
    return float(terrain.surface.height(p)) - terrain.elevation(points)
