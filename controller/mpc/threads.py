"""One BLAS thread inside every solve, whatever the process's BLAS setting.

The solves multiply matrices of tens to a few hundred rows. A multi-threaded BLAS spends more
time waking and joining its threads on such matrices than it spends on arithmetic: on this
project's 2-core machine the quintaped's NMPC solve took 31.8 ms with numpy's default threads
against 2.6 ms with one (``so3loco bench threads`` remeasures it). Nobody should have to set
``OMP_NUM_THREADS`` to get the fast figure, so each solve runs inside :data:`one_blas_thread`,
which lowers every BLAS library loaded in the process (numpy's and scipy's OpenBLAS, MKL,
BLIS, …) to one thread and restores the previous counts on exit. The libraries are found with
threadpoolctl once per process (a forked or spawned vector-env worker finds its own); a
library already on one thread is left alone, so the guard costs ~1 µs when nothing changes.
"""

from __future__ import annotations

import os

__all__ = ["OneBlasThread", "one_blas_thread", "blas_threads"]


class OneBlasThread:
    """Re-entrant context manager: BLAS on one thread inside, previous counts restored after."""

    def __init__(self) -> None:
        self._pid: int | None = None
        self._libs: list = []
        self._depth = 0
        self._saved: list[tuple[object, int]] = []

    def _libraries(self) -> list:
        if self._pid != os.getpid():  # a new process (fork or spawn) has its own libraries
            import numpy  # noqa: F401  (loads numpy's BLAS before the scan)
            import scipy.linalg  # noqa: F401  (and scipy's, a separate OpenBLAS in its wheels)
            from threadpoolctl import ThreadpoolController

            self._libs = [
                lib for lib in ThreadpoolController().lib_controllers if lib.user_api == "blas"
            ]
            self._pid = os.getpid()
            self._depth = 0
            self._saved = []
        return self._libs

    def __enter__(self) -> OneBlasThread:
        libs = self._libraries()
        if self._depth == 0:
            saved = []
            for lib in libs:
                n = lib.get_num_threads()
                if n is not None and n > 1:
                    lib.set_num_threads(1)
                    saved.append((lib, n))
            self._saved = saved
        self._depth += 1
        return self

    def __exit__(self, *exc) -> None:
        self._depth -= 1
        if self._depth == 0:
            for lib, n in self._saved:
                lib.set_num_threads(n)
            self._saved = []


one_blas_thread = OneBlasThread()
"""The process-wide guard the controllers enter around each solve."""


def blas_threads() -> dict[str, int]:
    """``{library file: threads}`` of every BLAS library loaded now (for tests and reports)."""
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_info

    return {
        info["filepath"]: int(info["num_threads"])
        for info in threadpool_info()
        if info["user_api"] == "blas"
    }
