"""A vector env's worker processes end with their driver, whatever ends the driver."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

DRIVER = textwrap.dedent(
    """
    import sys, time
    import gymnasium as gym
    import so3loco  # noqa: F401

    env = gym.make_vec("so3loco/QuadrupedSRB-v0", num_envs=3, workers=3)
    env.reset(seed=0)
    print(" ".join(str(p.pid) for p in env.unwrapped.worker_processes), flush=True)
    time.sleep(600)
    """
)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:  # a zombie is dead, waiting for its reaper
        return f.read().split(")")[-1].split()[0] != "Z"


@pytest.mark.forks
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_workers_end_within_5_s_of_their_driver(sig):
    driver = subprocess.Popen([sys.executable, "-c", DRIVER], stdout=subprocess.PIPE, text=True)
    try:
        pids = [int(p) for p in driver.stdout.readline().split()]
        assert len(pids) == 2 and all(_alive(p) for p in pids)
        driver.send_signal(sig)
        driver.wait(timeout=30)
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and any(_alive(p) for p in pids):
            time.sleep(0.05)
        assert not any(_alive(p) for p in pids), "a worker outlived its driver"
    finally:
        driver.kill()
        driver.wait()
