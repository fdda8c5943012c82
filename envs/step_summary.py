"""What a step reports about its new state, in one compiled call: the fall test, the tracking
errors, the reward terms and the observation's state blocks.

:func:`summarize` is the compiled twin of four readable references, which the tests hold it
to at every step of episodes on the ground, the wall, relief and a back-flip:

* :func:`~so3loco.envs.termination.fall_reason`, as an index into
  :data:`~so3loco.envs.termination.FALL_REASONS` (−1: none);
* ``LeggedEnv.errors``: ``‖v − v_d‖``, ``‖Log(R_dᵀ R)‖``, ``‖p − p_d‖``;
* :func:`~so3loco.envs.rewards.reward_terms`, unweighted, in the order of :data:`TERMS`;
* :func:`~so3loco.envs.observation.observe`'s base blocks but ``"command"``, written into the
  observation buffer (the step may switch the command after the reward; the env writes
  that block, the optional blocks, the noise and the clip).

The terrain's heights come in as numbers (``h``: the COM above the ground under it, ``h_ref``:
the reference point above the surface plane): a terrain is an object the env asks.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .rewards import WEIGHTS
from .termination import COS_TILT, LOW

__all__ = ["TERMS", "STATE_BLOCKS", "block_starts", "summarize"]

TERMS = ("velocity", "orientation", "height", "force", "alive")
""":func:`summarize`'s reward terms, in its order (the keys of :data:`~so3loco.envs.rewards.
WEIGHTS`)."""

assert set(TERMS) == set(WEIGHTS), "the compiled reward terms are the reward's terms"

STATE_BLOCKS = (
    "orientation", "ang_vel", "lin_vel", "height", "orient_error", "pos_error", "feet",
    "contact", "phase",
)  # fmt: skip
"""The observation blocks :func:`summarize` writes, in the order of its ``starts``."""


def block_starts(layout: dict[str, slice]) -> np.ndarray:
    """Where each of :data:`STATE_BLOCKS` starts in an :func:`~so3loco.envs.observation.
    obs_layout`, ``(9,)`` int64: :func:`summarize`'s ``starts``."""
    return np.array([layout[name].start for name in STATE_BLOCKS], dtype=np.int64)


@njit(cache=True, nogil=True)
def summarize(
    R, w, p, v, S, R_d, v_d, err, p_d, feet, contact, phase, h, h_ref, h_d, leg_length,
    forces, weight, starts, obs,
):  # fmt: skip
    """The step's numbers of the state ``(R (3, 3), w, p, v)`` (module docstring).

    Args:
        S: the surface frame ``(3, 3)``; ``R_d (3, 3)``, ``v_d (3,)``, ``err = Log(R_dᵀ R)``
            ``(3,)``: the tracking; ``p_d (3,)``: the reference point.
        feet: ``(n, 3)`` world; ``contact``: ``(n,)`` bool; ``phase``: the gait phase (rad).
        h: the COM's height above the ground under it; ``h_ref``: the reference point's above
            the surface plane; ``h_d``: the nominal height; ``leg_length`` (m).
        forces: ``(n, 3)`` the step's forces; ``weight``: m g (N).
        starts: ``(9,)`` where each of :data:`STATE_BLOCKS` starts in ``obs``
            (:func:`block_starts`); ``obs``: float64, the observation buffer.

    Returns ``(fall, errors (3,), terms (5,))``: the fall reason's index or −1, the errors
    (velocity, orientation, position) and the unweighted reward terms of :data:`TERMS`.
    """
    finite = True
    for a in (R.ravel(), w, p, v):
        for x in a:
            if not math.isfinite(x):
                finite = False
    dv = np.empty(3)
    dp = np.empty(3)
    for k in range(3):
        dv[k] = v[k] - v_d[k]
        dp[k] = p[k] - p_d[k]
    dv2 = dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2]
    err2 = err[0] * err[0] + err[1] * err[1] + err[2] * err[2]
    dp2 = dp[0] * dp[0] + dp[1] * dp[1] + dp[2] * dp[2]
    errors = np.array([math.sqrt(dv2), math.sqrt(err2), math.sqrt(dp2)])
    f2 = 0.0
    for i in range(forces.shape[0]):
        for k in range(3):
            f2 += forces[i, k] * forces[i, k]
    terms = np.array(
        [
            math.exp(-dv2 / 0.25),
            math.exp(-err2 / 0.1),
            math.exp(-((h - h_d) ** 2) / 0.005),
            f2 / weight**2,
            1.0,
        ]
    )
    fall = -1
    if not finite:
        fall = 0
    elif h < LOW * h_d:
        fall = 1
    elif h - h_ref > leg_length:
        fall = 2
    elif R[0, 2] * R_d[0, 2] + R[1, 2] * R_d[1, 2] + R[2, 2] * R_d[2, 2] < COS_TILT:
        fall = 3
    elif p[2] < LOW * h_d:
        fall = 4
    # the observation's state blocks, as observation.py defines them
    o_R, o_w, o_v, o_h, o_err, o_p, o_feet, o_c, o_phase = starts
    for r in range(3):
        for c in range(3):
            obs[o_R + 3 * r + c] = S[0, r] * R[0, c] + S[1, r] * R[1, c] + S[2, r] * R[2, c]
    for k in range(3):
        obs[o_w + k] = w[k]
        obs[o_v + k] = R[0, k] * v[0] + R[1, k] * v[1] + R[2, k] * v[2]
        obs[o_err + k] = err[k]
        obs[o_p + k] = R[0, k] * dp[0] + R[1, k] * dp[1] + R[2, k] * dp[2]
    obs[o_h] = h
    for i in range(feet.shape[0]):
        d0, d1, d2 = feet[i, 0] - p[0], feet[i, 1] - p[1], feet[i, 2] - p[2]
        for k in range(3):
            obs[o_feet + 3 * i + k] = d0 * R[0, k] + d1 * R[1, k] + d2 * R[2, k]
        obs[o_c + i] = 1.0 if contact[i] else 0.0
    obs[o_phase] = math.sin(phase)
    obs[o_phase + 1] = math.cos(phase)
    return fall, errors, terms
