"""How much work the machine gives right now: the controls for timed figures.

:func:`spin_seconds` is how fast one process runs Python now; :func:`parallel_capacity` how
much more work ``n`` processes get done at once.

On a shared machine the cores a process sees are not always the cores it gets: with the host
busy, two processes on "2 cores" can run barely faster than one. :func:`parallel_capacity`
measures it the simplest way, with the same pure-Python loop in 1 and in ``n`` independent
processes at once; a benchmark that quotes a speed-up over cores records it beside its own.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import time

__all__ = ["parallel_capacity", "spin_seconds", "torch_threads", "torch_threads_beside"]


def _spin(iterations: int) -> float:
    start = time.perf_counter()
    x = 0
    for i in range(iterations):
        x += i
    return time.perf_counter() - start


def spin_seconds(iterations: int = 5_000_000, repeats: int = 3) -> float:
    """The fastest of ``repeats`` runs of a fixed pure-Python loop, in seconds: how fast this
    machine runs Python right now. Its speed drifts (up to 2.5x within a session on this
    project's machine), so benchmarks that quote absolute times record it beside them."""
    return min(_spin(iterations) for _ in range(repeats))


def spin_note(spin: list[float]) -> str:
    """The line a benchmark prints for its ``machine_spin_s`` (before, after)."""
    return (
        f"(this machine: a 5 M-step Python loop in {spin[0]:.3f} s / {spin[1]:.3f} s, "
        "before / after)"
    )


def parallel_capacity(n: int = 2, iterations: int = 5_000_000) -> float:
    """Work done per second by ``n`` processes at once over that of one (``n`` = ideal)."""
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    alone = _spin(iterations)
    with ctx.Pool(n) as pool:
        together = max(pool.map(_spin, [iterations] * n))
    return n * alone / together


def torch_threads_beside(env_processes: int) -> int:
    """torch's threads in a process whose envs step in ``env_processes`` processes (this one
    among them): the cores they leave, at least 1.

    torch's threads spin-wait between operations; with one env process per core they take
    the time of the env processes on the other cores, as a core of their own would not
    (``train residual --torch-threads 1`` against ``2`` measures it; the README has the
    figures of its last run).
    """
    return max(1, (os.cpu_count() or 1) - env_processes + 1)


@contextlib.contextmanager
def torch_threads(n: int):
    """torch on ``n`` threads inside, the previous count restored after."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)
