"""Behaviour held across refactors: the episodes of ``behaviour_episodes.py`` give the steps,
rewards and final observations recorded on the code before the compiled kernels became the
only implementation (``tests/data/behaviour_episodes.npz``), to 1e-6."""

import numpy as np
import pytest
from behaviour_episodes import EPISODES, RECORDING, run

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def recorded():
    with np.load(RECORDING) as data:
        return {key: data[key] for key in data.files}


@pytest.mark.parametrize("name", sorted(EPISODES))
def test_episode_as_recorded(name, recorded):
    result = run(name)
    rewards = recorded[f"{name}/rewards"]
    assert len(result["rewards"]) == len(rewards), "the episode ended at another step"
    np.testing.assert_allclose(result["rewards"], rewards, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(result["obs"], recorded[f"{name}/obs"], rtol=1e-6, atol=1e-6)
