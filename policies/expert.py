"""The NMPC expert with stable-baselines3's policy interface.

The NMPC needs the simulator's full state, not the observation, so the expert holds the env
(a Gymnasium env or an SB3 ``VecEnv``) and asks it for ``expert_action()``: the NMPC's first
forces at the env's current state mapped into the ``"grf"`` action space. Give it an env in
``action_mode="grf"``; its actions applied there reproduce the NMPC's forces.
"""

from __future__ import annotations

import numpy as np

__all__ = ["NMPCExpert"]


class NMPCExpert:
    """``predict(obs, state, episode_start, deterministic) -> (actions, state)`` like SB3's."""

    def __init__(self, env):
        self.env = env

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        if hasattr(self.env, "env_method"):  # a VecEnv: one action per sub-env
            actions = np.stack(self.env.env_method("expert_action"))
        else:
            actions = self.env.unwrapped.expert_action()
        return actions, state
