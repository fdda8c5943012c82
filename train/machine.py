"""How much parallel work the machine gives right now: the control for multi-core figures.

On a shared machine the cores a process sees are not always the cores it gets: with the host
busy, two processes on "2 cores" can run barely faster than one. :func:`parallel_capacity`
measures it the simplest way, with the same pure-Python loop in 1 and in ``n`` independent
processes at once; a benchmark that quotes a speed-up over cores records it beside its own.
"""

from __future__ import annotations

import multiprocessing as mp
import time

__all__ = ["parallel_capacity"]


def _spin(iterations: int) -> float:
    start = time.perf_counter()
    x = 0
    for i in range(iterations):
        x += i
    return time.perf_counter() - start


def parallel_capacity(n: int = 2, iterations: int = 5_000_000) -> float:
    """Work done per second by ``n`` processes at once over that of one (``n`` = ideal)."""
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    alone = _spin(iterations)
    with ctx.Pool(n) as pool:
        together = max(pool.map(_spin, [iterations] * n))
    return n * alone / together
