"""DAQP's C solver called from compiled code, for every controller that solves a dense QP.

The DAQP Python extension exports its C functions; declared as numba external functions
(pointers passed as integers) they are callable from nopython code and cache to disk. The
struct layouts are those of daqp 0.11 (csrc/include/types.h and api.h of its sdist);
``tests/test_daqp_c.py`` holds :func:`daqp_solve_duals` to ``daqp.solve``:

    DAQPProblem  {int n, m, ms; double *H, *f, *A, *bupper, *blower; int *sense;
                  int *break_points; int nh, problem_type}                    80 bytes
    DAQPResult   {double *x, *lam; double fval, soft_slack; int exitflag, iter, nodes;
                  double solve_time, setup_time}                              64 bytes
    DAQPSettings 136 bytes, filled by daqp_default_settings, primal_tol first

:data:`DAQP_C_API` says whether the installed DAQP has these layouts; where it does not, the
controllers call DAQP through its Python interface instead (:class:`~.qp.DAQPBackend`).
"""

from __future__ import annotations

import numpy as np
from numba import config as numba_config
from numba import njit

__all__ = ["DAQP_C_API", "daqp_settings", "daqp_solve", "daqp_solve_duals", "start_active"]


def _load_daqp():
    import daqp
    import llvmlite.binding as llvm
    from numba import types

    llvm.load_library_permanently(daqp.__file__)
    quadprog = types.ExternalFunction(
        "daqp_quadprog", types.void(types.intp, types.intp, types.intp)
    )
    defaults = types.ExternalFunction("daqp_default_settings", types.void(types.intp))
    return quadprog, defaults


_daqp_quadprog, _daqp_default_settings = _load_daqp()


def _daqp_layout_known() -> bool:
    """True for the DAQP version whose struct layouts are written above (0.11.x)."""
    from importlib.metadata import version

    return version("daqp").split(".")[:2] == ["0", "11"]


DAQP_C_API = _daqp_layout_known() and not numba_config.DISABLE_JIT
"""Whether the compiled call may use DAQP's C API (a DAQP of known layout, and numba
compiling: under ``NUMBA_DISABLE_JIT=1`` the loop runs as Python and calls DAQP from Python);
otherwise DAQP is called from Python."""


@njit(cache=True)
def daqp_settings(primal_tol):
    """A DAQPSettings buffer with DAQP's defaults and ``primal_tol``."""
    buf = np.zeros(32)  # 256 bytes, more than the struct's 136
    _daqp_default_settings(buf.ctypes.data)
    buf[0] = primal_tol
    return buf


@njit(cache=True)
def daqp_solve_duals(H, f, A, bupper, blower, sense, settings):
    """``min ½xᵀHx + fᵀx s.t. blower ≤ A x ≤ bupper`` by DAQP's C ``daqp_quadprog``.

    ``H (n, n)``, ``A (m, n)`` C-contiguous; ``sense (m,)`` DAQP's row flags (5: an
    equality; 1: start with the upper bound active, 3: the lower). Returns ``(x, lam,
    exitflag, iterations)``, ``lam (m,)`` the duals: > 0 where the upper bound is active,
    < 0 where the lower is.
    """
    n = H.shape[0]
    m = A.shape[0]
    x = np.zeros(n)
    lam = np.zeros(max(m, 1))
    prob = np.zeros(10, np.int64)
    p32 = prob.view(np.int32)
    p32[0] = n
    p32[1] = m
    p32[2] = 0  # no simple bounds: every row is in A
    prob[2] = H.ctypes.data
    prob[3] = f.ctypes.data
    prob[4] = A.ctypes.data
    prob[5] = bupper.ctypes.data
    prob[6] = blower.ctypes.data
    prob[7] = sense.ctypes.data
    res = np.zeros(8, np.int64)
    res[0] = x.ctypes.data
    res[1] = lam.ctypes.data
    _daqp_quadprog(res.ctypes.data, prob.ctypes.data, settings.ctypes.data)
    r32 = res.view(np.int32)
    return x, lam[:m], r32[8], r32[9]


@njit(cache=True)
def daqp_solve(H, f, A, bupper, blower, sense, settings):
    """:func:`daqp_solve_duals` without the duals: ``(x, exitflag, iterations)``."""
    x, _, flag, iterations = daqp_solve_duals(H, f, A, bupper, blower, sense, settings)
    return x, flag, iterations


@njit(cache=True)
def start_active(sense, lam):
    """DAQP's warm start (its ``daqp_dual_init_active``): the rows active at ``lam`` start
    active in ``sense``, the others inactive; equalities (flag 5) stay as they are."""
    for j in range(sense.shape[0]):
        if sense[j] & 4:
            continue
        if lam[j] > 1e-12:
            sense[j] = 1
        elif lam[j] < -1e-12:
            sense[j] = 3
        else:
            sense[j] = 0
