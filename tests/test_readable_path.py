"""The readable path: the same kernels run as Python under ``NUMBA_DISABLE_JIT=1`` and give
what the compiled ones give (an env episode of each fidelity, the NMPC and the convex MPC)."""

import json
import os
import subprocess
import sys

import pytest

SCRIPT = """
import json, sys
import gymnasium as gym
import numpy as np
import so3loco  # noqa: F401

out = {}
for env_id, kwargs, steps in (
    ("so3loco/QuadrupedSRB-v0", dict(command=(1.0, 0.0, 0.3)), 6),
    ("so3loco/QuadrupedSRB-v0", dict(command=(1.0, 0.0, 0.0), controller="convex_mpc"), 4),
    ("so3loco/Quadruped-v0", dict(command=(0.5, 0.0, 0.0)), 3),
):
    env = gym.make(env_id, action_mode="residual", **kwargs)
    obs, _ = env.reset(seed=1)
    rewards = []
    for _ in range(steps):
        obs, r, *_ = env.step(np.zeros(env.action_space.shape, np.float32))
        rewards.append(r)
    out[env_id + str(sorted(kwargs))] = [rewards, obs.tolist()]
json.dump(out, sys.stdout)
"""


def _run(disable_jit: bool) -> dict:
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1" if disable_jit else "0"}
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    return json.loads(done.stdout)


@pytest.mark.slow
def test_the_kernels_as_python_give_what_they_give_compiled():
    import numpy as np

    compiled, readable = _run(False), _run(True)
    assert compiled.keys() == readable.keys()
    for key in compiled:
        for a, b in zip(compiled[key], readable[key], strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6, err_msg=key)
