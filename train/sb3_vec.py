"""stable-baselines3's ``VecEnv`` over the native vector env
(:mod:`so3loco.envs.vectorized.vector`).

SB3 resets an env in the step its episode ends and reports the end in that env's info:
``terminal_observation`` and ``TimeLimit.truncated`` (as its ``DummyVecEnv`` does). The
adapter runs the vector env in Gymnasium's ``"same_step"`` autoreset mode, which does the
same, and takes each env's own info dict (``LeggedVectorEnv.step_envs``: SB3's list of
dicts, with no stacking into Gymnasium's vector layout to undo). Seeds follow SB3:
``venv.seed(s)`` seeds env i with ``s + i`` at the next reset. Observations, rewards and
dones are those of SB3's own ``DummyVecEnv`` over the same envs (``tests/test_vector.py``),
so a training run does not depend on which of the two steps it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

__all__ = ["SB3VectorEnv", "unbatch_info"]


def unbatch_info(info: dict, i: int) -> dict:
    """Env ``i``'s own info from Gymnasium's vector layout (keys whose ``_key`` mask is set)."""
    out: dict[str, Any] = {}
    for key, value in info.items():
        if key.startswith("_") or not info.get(f"_{key}", np.zeros(i + 1, bool))[i]:
            continue
        out[key] = unbatch_info(value, i) if isinstance(value, dict) else value[i]
    return out


class SB3VectorEnv(VecEnv):
    """SB3 ``VecEnv`` of a :class:`~so3loco.envs.vectorized.vector.LeggedVectorEnv`.

    Args:
        vector_env: made with ``autoreset_mode="same_step"`` (``ValueError`` otherwise).
    """

    def __init__(self, vector_env):
        from gymnasium.vector import AutoresetMode

        if vector_env.metadata.get("autoreset_mode") is not AutoresetMode.SAME_STEP:
            raise ValueError(
                "SB3VectorEnv needs a vector env made with autoreset_mode='same_step', got "
                f"{vector_env.metadata.get('autoreset_mode')!r}"
            )
        self.vector_env = vector_env
        super().__init__(
            vector_env.num_envs,
            vector_env.single_observation_space,
            vector_env.single_action_space,
        )
        self._actions: np.ndarray | None = None

    def reset(self):
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        options = self._options[0] if self._options else {}
        if any(o != options for o in self._options):
            raise ValueError("SB3VectorEnv takes the same reset options for every env")
        obs, info = self.vector_env.reset(seed=seeds, options=options or None)
        self.reset_infos = [unbatch_info(info, i) for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        obs, rewards, terminated, truncated, envs = self.vector_env.step_envs(self._actions)
        dones = terminated | truncated
        infos = []
        for i, info in enumerate(envs):
            if dones[i]:
                own = dict(info["final_info"])
                own["terminal_observation"] = info["final_obs"]
                self.reset_infos[i] = {
                    k: v for k, v in info.items() if k not in ("final_info", "final_obs")
                }
            else:
                own = dict(info)
            own["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            infos.append(own)
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.vector_env.close()

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)

    def get_attr(self, attr_name: str, indices=None) -> list:
        values = self.vector_env.unwrapped.call(attr_name)
        return [values[i] for i in self._indices(indices)]

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        raise NotImplementedError(
            "SB3VectorEnv cannot set env attributes; make the vector env with the kwargs instead"
        )

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list:
        values = self.vector_env.unwrapped.call(method_name, *args, **kwargs)
        return [values[i] for i in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._indices(indices))  # plain LeggedEnvs, no Gymnasium wrappers
