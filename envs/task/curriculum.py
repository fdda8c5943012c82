"""A terrain curriculum: the level follows how far the robot got, as legged_gym's does.

At the end of each episode (terminated or truncated) the wrapper compares the distance the
COM made good on the surface, d, with the distance the command asked for, D = |v_cmd| t
(t the episode's length so far):

    d ≥ promote · D and no fall   →  level + 1   (at most 9)
    d < demote · D or a fall      →  level − 1   (at least 0)

and sets ``env.unwrapped.terrain_level``; the next ``reset`` draws its terrain at the new
level. ``info["terrain_level"]`` at every step says the level of the running episode.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from .terrains import TERRAIN_LEVELS

__all__ = ["TerrainCurriculum"]


class TerrainCurriculum(gym.Wrapper):
    """Moves ``terrain_level`` between episodes (module docstring).

    Args:
        env: a so3loco env with a terrain (any kind; on "flat" the level changes nothing).
        promote, demote: the fractions of the commanded distance above which the level goes
            up and below which it goes down, ``0 ≤ demote ≤ promote``.
    """

    def __init__(self, env: gym.Env, promote: float = 0.8, demote: float = 0.4):
        if not 0.0 <= demote <= promote:
            raise ValueError(f"need 0 <= demote <= promote, got demote={demote}, promote={promote}")
        super().__init__(env)
        self.promote, self.demote = float(promote), float(demote)
        self._start = None
        self.history: list[int] = []  # the level of each finished episode

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._start = self.env.unwrapped.state.p.copy()
        info["terrain_level"] = self.env.unwrapped.terrain_level
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        u = self.env.unwrapped
        info["terrain_level"] = u.terrain_level
        if terminated or truncated:
            self.history.append(u.terrain_level)
            surface = u.surface
            made = float(np.linalg.norm(surface.project(u.state.p) - surface.project(self._start)))
            c = u.command
            asked = float(np.hypot(c.vx, c.vy)) * float(info["time"])
            level = u.terrain_level
            if not terminated and made >= self.promote * asked:
                level = min(level + 1, TERRAIN_LEVELS - 1)
            elif terminated or made < self.demote * asked:
                level = max(level - 1, 0)
            u.terrain_level = level
        return obs, reward, terminated, truncated, info
