"""What a step reports about its new state, in one compiled call: the fall test, the tracking
errors, the reward terms and the observation's state blocks.

:func:`summarize` composes the kernels of the modules that define each:
:func:`~so3loco.envs.termination.fall_index`, :func:`~so3loco.envs.rewards.tracking_errors`,
:func:`~so3loco.envs.rewards.terms` and :func:`~so3loco.envs.observation.state_blocks_into`
(the env writes the ``"command"`` block, the optional blocks, the noise and the clip: the
step may switch the command after the reward).

The terrain's heights come in as numbers (``h``: the COM above the ground under it, ``h_ref``:
the reference point above the surface plane): a terrain is an object the env asks.
"""

from __future__ import annotations

from numba import njit

from .observation import state_blocks_into
from .rewards import WEIGHTS, terms, tracking_errors
from .termination import fall_index

__all__ = ["TERMS", "summarize"]

TERMS = tuple(WEIGHTS)
""":func:`summarize`'s reward terms, in its order."""


@njit(cache=True, nogil=True)
def summarize(
    R,
    w,
    p,
    v,
    S,
    R_d,
    v_d,
    err,
    p_d,
    feet,
    contact,
    phase,
    h,
    h_ref,
    h_d,
    leg_length,
    forces,
    weight,
    starts,
    obs,
):
    """The step's numbers of the state ``(R (3, 3), w, p, v)`` (module docstring).

    Args:
        S: the surface frame ``(3, 3)``; ``R_d (3, 3)``, ``v_d (3,)``, ``err = Log(R_dᵀ R)``
            ``(3,)``: the tracking; ``p_d (3,)``: the reference point.
        feet: ``(n, 3)`` world; ``contact``: ``(n,)`` bool; ``phase``: the gait phase (rad).
        h: the COM's height above the ground under it; ``h_ref``: the reference point's above
            the surface plane; ``h_d``: the nominal height; ``leg_length`` (m).
        forces: ``(n, 3)`` the step's forces; ``weight``: m g (N).
        starts: ``(9,)`` where each state block starts in ``obs``
            (:func:`~so3loco.envs.observation.block_starts`); ``obs``: float64, the buffer.

    Returns ``(fall, errors (3,), terms (5,))``: the fall reason's index or −1, the errors
    (velocity, orientation, position) and the unweighted reward terms of :data:`TERMS`.
    """
    fall = fall_index(R, w, p, v, R_d, h, h_ref, h_d, leg_length)
    errors = tracking_errors(v, v_d, err, p, p_d)
    raw = terms(v, v_d, err, h, h_d, forces, weight)
    state_blocks_into(R, w, p, v, S, err, p_d, feet, contact, phase, h, starts, obs)
    return fall, errors, raw
