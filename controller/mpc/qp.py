"""The Gauss-Newton QP of one NMPC iteration: two formulations and their solver back-ends.

One iteration solves, in the force deviations δU of the stance (k, leg) pairs only (swing
forces are eliminated, (15)):

    min  Σ_k ½ y_kᵀ Q''_k y_k + y_kᵀ Q'_k h_k + ½ δUᵀ R̃ δU + δUᵀ R̃ (U − U_d)
    s.t. y_{k+1} = A_k y_k + B_k δu_k,  y_0 = 0,     lo ≤ C (U + δU) ≤ hi       (42)–(44)

``Q''_k = (∂h/∂x)ᵀ Q̃ (∂h/∂x)`` and ``Q'_k h_k = (∂h/∂x)ᵀ Q̃ h_k`` (6)–(7). docs/paper.md shows the
unconstrained GN step followed by the prox (44) is this one constrained QP.

* ``"sparse"`` keeps y as variables (section IV-C): 12 N + n_u variables, banded equalities.
* ``"condensed"`` eliminates them, ``Y = G δU`` with ``G`` the stacked sensitivities (8)–(9),
  leaving the dense ``H = Gᵀ Q'' G + R̃`` in n_u variables (48 for the paper's trot).

Back-ends take either form through :class:`QP`: ``dense()`` or ``sparse()`` views, and a
``key`` naming the sparsity pattern (the contact schedule), so OSQP keeps one factorisation
pattern per key and only updates values.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import scipy.sparse as sp
from numba import njit

__all__ = [
    "QP",
    "QPResult",
    "QPBackend",
    "OSQPBackend",
    "DAQPBackend",
    "BACKENDS",
    "FORMULATIONS",
    "make_backend",
    "condense",
    "build_sparse",
]


@dataclass
class QP:
    """``min ½ zᵀPz + qᵀz  s.t.  l ≤ A z ≤ u`` with dense or COO (upper-triangular P) data.

    ``n_u`` leading entries of z are δU; the rest (sparse form) are the y_k.
    """

    key: tuple
    n: int
    n_u: int
    q: np.ndarray
    l: np.ndarray  # noqa: E741
    u: np.ndarray
    P_dense: np.ndarray | None = None
    A_dense: np.ndarray | None = None
    pattern: _Pattern | None = None
    P_vals: np.ndarray | None = None
    A_vals: np.ndarray | None = None

    def dense(self) -> tuple[np.ndarray, np.ndarray]:
        """``(P, A)`` as dense arrays."""
        if self.P_dense is None:
            pat = self.pattern
            P = np.zeros((self.n, self.n))
            P[pat.P_rows, pat.P_cols] = self.P_vals
            P = P + np.triu(P, 1).T
            A = np.zeros((len(self.l), self.n))
            A[pat.A_rows, pat.A_cols] = self.A_vals
            self.P_dense, self.A_dense = P, A
        return self.P_dense, self.A_dense

    def sparse(self) -> tuple[_Pattern, np.ndarray, np.ndarray]:
        """``(pattern, P values, A values)`` in the pattern's CSC order."""
        if self.pattern is None:
            pat = _dense_pattern(self.key, self.n, self.A_dense)
            self.pattern = pat
            self.P_vals = self.P_dense[pat.P_rows, pat.P_cols]
            self.A_vals = self.A_dense[pat.A_rows, pat.A_cols]
        return self.pattern, self.P_vals[self.pattern.P_perm], self.A_vals[self.pattern.A_perm]


class _Pattern:
    """A fixed COO pattern and the permutation that puts its values in CSC order."""

    def __init__(self, n: int, m: int, P_rows, P_cols, A_rows, A_cols):
        self.n, self.m = n, m
        self.P_rows, self.P_cols = np.asarray(P_rows), np.asarray(P_cols)
        self.A_rows, self.A_cols = np.asarray(A_rows), np.asarray(A_cols)
        self.P_csc, self.P_perm = self._csc(self.P_rows, self.P_cols, (n, n))
        self.A_csc, self.A_perm = self._csc(self.A_rows, self.A_cols, (m, n))

    @staticmethod
    def _csc(rows, cols, shape):
        tag = np.arange(1, len(rows) + 1, dtype=float)
        mat = sp.coo_matrix((tag, (rows, cols)), shape=shape).tocsc()
        if mat.nnz != len(rows):
            raise RuntimeError("QP pattern has duplicate entries")
        mat.sort_indices()
        perm = mat.data.astype(np.int64) - 1
        return mat, perm

    def matrices(
        self, P_data: np.ndarray, A_data: np.ndarray
    ) -> tuple[sp.csc_matrix, sp.csc_matrix]:
        P = self.P_csc.copy()
        P.data = P_data.copy()
        A = self.A_csc.copy()
        A.data = A_data.copy()
        return P, A


_PATTERNS: OrderedDict = OrderedDict()


def _cached(key, make):
    pat = _PATTERNS.get(key)
    if pat is None:
        pat = make()
        _PATTERNS[key] = pat
        if len(_PATTERNS) > 64:
            _PATTERNS.popitem(last=False)
    return pat


def _dense_pattern(key, n, A_dense) -> _Pattern:
    def make():
        iu, ju = np.triu_indices(n)
        m = A_dense.shape[0]
        ar, ac = np.nonzero(np.kron(np.eye(n // 3), np.ones((m * 3 // n, 3))))
        return _Pattern(n, m, iu, ju, ar, ac)

    return _cached(("dense",) + tuple(key), make)


@njit(cache=True, inline="always")
def condense(A, Bu, col_start, Qpp, qy, r_diag, r_lin):
    """The condensed QP ``H = Gᵀ Q'' G + R̃``, ``g = Gᵀ Q' h + R̃ (U − U_d)`` and ``G``.

    ``A (N, 12, 12)``: the state Jacobians (31) (``A_0`` is not read: ``y_0 = 0``), with the
    SRB's structure: the (φ, w) rows do not read (p, v), whose rows are
    ``[[𝕀, Δt 𝕀], [0, 𝕀]]`` (Δt read from ``A``); ``Bu (12, n_u)``: the input Jacobians (32)
    on the stance columns, step k's in ``col_start[k]:col_start[k+1]``; ``Qpp (N, 12, 12)``,
    ``qy (N, 12)``: Q''_k and Q'_k h_k (6)–(7) on ``y_{k+1}``; ``r_diag, r_lin (n_u,)``: R̃ and
    R̃ (U − U_d).

    G forward, ``G_k = A_k G_{k−1} + B_k`` on step k's columns, then a backward recursion
    ``P_j = Q''_j + A_{j+1}ᵀ P_{j+1} A_{j+1}``, ``λ_j = Q'_j h_j + A_{j+1}ᵀ λ_{j+1}``: H's
    block column j is ``G_jᵀ P_j B_j`` and g's block j is ``B_jᵀ λ_j``, so H costs
    O(n_u²·12) once instead of per step. Returns ``H (n_u, n_u)`` (symmetric),
    ``g (n_u,)``, ``G (N, 12, n_u)``.
    """
    n = A.shape[0]
    n_u = Bu.shape[1]
    G = np.zeros((n, 12, n_u))
    for k in range(n):
        if k > 0:
            Ak = A[k]
            dt = Ak[6, 9]
            for c in range(col_start[k]):
                for a in range(6):
                    acc = 0.0
                    for b in range(6):
                        acc += Ak[a, b] * G[k - 1, b, c]
                    G[k, a, c] = acc
                for a in range(3):
                    G[k, 6 + a, c] = G[k - 1, 6 + a, c] + dt * G[k - 1, 9 + a, c]
                    G[k, 9 + a, c] = G[k - 1, 9 + a, c]
        for c in range(col_start[k], col_start[k + 1]):
            for a in range(12):
                G[k, a, c] = Bu[a, c]
    H = np.zeros((n_u, n_u))
    g = np.zeros(n_u)
    P = Qpp[n - 1].copy()
    lam = qy[n - 1].copy()
    PA = np.zeros((12, 12))
    lam_new = np.zeros(12)
    WG = np.zeros((12, n_u))
    for j in range(n - 1, -1, -1):
        if j < n - 1:
            # A = [[A₁₁, 0], [0, A₂₂]], A₁₁ (6×6) on (φ, w), A₂₂ = [[𝕀, Δt 𝕀], [0, 𝕀]] on (p, v)
            Aj = A[j + 1]
            dt = Aj[6, 9]
            for a in range(12):
                for b in range(6):
                    acc = 0.0
                    for c in range(6):
                        acc += P[a, c] * Aj[c, b]
                    PA[a, b] = acc
                for b in range(3):
                    PA[a, 6 + b] = P[a, 6 + b]
                    PA[a, 9 + b] = dt * P[a, 6 + b] + P[a, 9 + b]
            for b in range(12):
                for a in range(6):
                    acc = Qpp[j, a, b]
                    for c in range(6):
                        acc += Aj[c, a] * PA[c, b]
                    P[a, b] = acc
                for a in range(3):
                    P[6 + a, b] = Qpp[j, 6 + a, b] + PA[6 + a, b]
                    P[9 + a, b] = Qpp[j, 9 + a, b] + dt * PA[6 + a, b] + PA[9 + a, b]
            for a in range(12):
                acc = qy[j, a]
                for c in range(12):
                    acc += Aj[c, a] * lam[c]
                lam_new[a] = acc
            lam[:] = lam_new
        for c2 in range(col_start[j], col_start[j + 1]):
            for a in range(12):
                acc = 0.0
                for b in range(12):
                    acc += P[a, b] * G[j, b, c2]
                WG[a, c2] = acc  # P_j B_j, column c2
            acc = 0.0
            for a in range(12):
                acc += G[j, a, c2] * lam[a]
            g[c2] = acc
            for c1 in range(c2 + 1):
                acc = 0.0
                for a in range(12):
                    acc += G[j, a, c1] * WG[a, c2]
                H[c1, c2] = acc
    for c1 in range(n_u):
        H[c1, c1] += r_diag[c1]
        g[c1] += r_lin[c1]
        for c2 in range(c1 + 1, n_u):
            H[c2, c1] = H[c1, c2]
    return H, g, G


def _sparse_pattern(key, n, n_u, cols) -> _Pattern:
    def make():
        P_rows, P_cols = [np.arange(n_u)], [np.arange(n_u)]
        iu, ju = np.triu_indices(12)
        for k in range(n):
            off = n_u + 12 * k
            P_rows.append(off + iu)
            P_cols.append(off + ju)
        A_rows, A_cols = [], []
        bi, bj = np.meshgrid(np.arange(12), np.arange(12), indexing="ij")
        for k in range(n):
            row = 12 * k
            A_rows.append(row + np.arange(12))  # y_{k+1}
            A_cols.append(n_u + 12 * k + np.arange(12))
            if k > 0:  # −A_k y_k
                A_rows.append(row + bi.ravel())
                A_cols.append(n_u + 12 * (k - 1) + bj.ravel())
            sl = cols[k]
            w = sl.stop - sl.start
            if w:
                ri, cj = np.meshgrid(np.arange(12), np.arange(sl.start, sl.stop), indexing="ij")
                A_rows.append(row + ri.ravel())
                A_cols.append(cj.ravel())
        n_f = n_u // 3
        ci, cj = np.meshgrid(np.arange(5), np.arange(3), indexing="ij")
        for f in range(n_f):
            A_rows.append(12 * n + 5 * f + ci.ravel())
            A_cols.append(3 * f + cj.ravel())
        return _Pattern(
            n_u + 12 * n,
            12 * n + 5 * n_f,
            np.concatenate(P_rows),
            np.concatenate(P_cols),
            np.concatenate(A_rows),
            np.concatenate(A_cols),
        )

    return _cached(("sparse",) + tuple(key), make)


def build_sparse(key, A, Bu, col_start, Qpp, qy, r_u, C, lo_c, hi_c, U) -> tuple[QP, None]:
    """Sparse QP of section IV-C: ``z = (δU, y_1, …, y_N)``; equalities first, then (14).

    Args: ``A (N, 12, 12)``, ``Bu (12, n_u)``, ``col_start (N+1,)``, ``Qpp (N, 12, 12)``,
    ``qy (N, 12)`` as :func:`condense` reads them; ``r_u``: (R̃ diagonal, R̃ (U − U_d)), both
    ``(n_u,)``; ``C, lo_c, hi_c``: the stacked rows of (14) on U; ``U (n_u,)`` the forces.
    """
    n = A.shape[0]
    cols = [slice(int(col_start[k]), int(col_start[k + 1])) for k in range(n)]
    n_u = U.shape[0]
    pat = _sparse_pattern(key, n, n_u, cols)
    iu, ju = np.triu_indices(12)
    Qs = 0.5 * (Qpp + np.swapaxes(Qpp, 1, 2))
    P_vals = np.concatenate([r_u[0], Qs[:, iu, ju].ravel()])
    parts = []
    for k in range(n):
        parts.append(np.ones(12))
        if k > 0:
            parts.append(-A[k].ravel())
        if cols[k].stop > cols[k].start:
            parts.append(-Bu[:, cols[k]].ravel())
    n_f = n_u // 3
    parts.append(np.tile(C[:5, :3].ravel(), n_f))
    A_vals = np.concatenate(parts)
    CU = C @ U
    l = np.concatenate([np.zeros(12 * n), lo_c - CU])  # noqa: E741
    u = np.concatenate([np.zeros(12 * n), hi_c - CU])
    q = np.concatenate([r_u[1], qy.reshape(-1)])
    return QP(
        key=key, n=n_u + 12 * n, n_u=n_u, q=q, l=l, u=u, pattern=pat, P_vals=P_vals, A_vals=A_vals
    ), None


FORMULATIONS = ("condensed", "sparse")


@dataclass
class QPResult:
    """Solution ``x`` (None when the solve failed), success flag, solver iterations, seconds."""

    x: np.ndarray | None
    ok: bool
    iterations: int
    seconds: float
    status: str


class QPBackend(Protocol):
    """What the NMPC needs from a QP solver."""

    name: str

    def solve(self, qp: QP) -> QPResult: ...

    def reset(self) -> None:
        """Forget every warm start (a new episode)."""
        ...


class DAQPBackend:
    """Dense dual active-set solver DAQP; warm-started from the last active set of a key."""

    name = "daqp"

    def __init__(self, primal_tol: float = 1e-7):
        self._tol = primal_tol
        self.warm_starts: dict = {}
        """Sparsity key -> the duals of its last solve (the next one's start; plain arrays,
        so the back-end pickles); the 64 newest keys."""

    def reset(self) -> None:
        self.warm_starts.clear()

    def solve(self, qp: QP) -> QPResult:
        H, A = qp.dense()
        sense = np.zeros(len(qp.l), dtype=np.int32)
        sense[qp.l == qp.u] = 5
        lam = self.warm_starts.get(qp.key)
        if lam is not None and len(lam) != len(qp.l):
            lam = None
        import daqp

        t0 = time.perf_counter()
        x, _, flag, info = daqp.solve(
            H, qp.q, A, qp.u, qp.l, sense, primal_tol=self._tol, dual_start=lam
        )
        dt = time.perf_counter() - t0
        ok = flag >= 1 and np.all(np.isfinite(x))
        if ok:
            self.warm_starts[qp.key] = np.array(info["lam"])
            if len(self.warm_starts) > 64:
                self.warm_starts.pop(next(iter(self.warm_starts)))
        return QPResult(
            np.array(x) if ok else None,
            bool(ok),
            int(info["iterations"]),
            dt,
            f"daqp exitflag {flag}" + ("" if ok or flag < 1 else ", non-finite solution"),
        )


class OSQPBackend:
    """Sparse ADMM solver OSQP; one solver per sparsity key, values updated in place."""

    name = "osqp"

    def __init__(self, eps: float = 1e-5, max_iter: int = 4000):
        self._settings = dict(
            eps_abs=eps,
            eps_rel=eps,
            max_iter=max_iter,
            polishing=False,
            warm_starting=True,
            verbose=False,
        )
        self._solvers: OrderedDict = OrderedDict()

    def reset(self) -> None:
        self._solvers.clear()

    def __getstate__(self) -> dict:
        """OSQP's solver objects do not pickle: a copy sets its solvers up afresh (their
        warm starts are lost; the solutions agree to OSQP's tolerance)."""
        state = self.__dict__.copy()
        state["_solvers"] = OrderedDict()
        return state

    def solve(self, qp: QP) -> QPResult:
        pat, Px, Ax = qp.sparse()
        t0 = time.perf_counter()
        solver = self._solvers.get(qp.key)
        if solver is None or solver[0] is not pat:
            P, A = pat.matrices(Px, Ax)
            import osqp

            s = osqp.OSQP()
            s.setup(P, qp.q, A, qp.l, qp.u, **self._settings)
            self._solvers[qp.key] = (pat, s)
            if len(self._solvers) > 16:
                self._solvers.popitem(last=False)
        else:
            s = solver[1]
            s.update(q=qp.q, l=qp.l, u=qp.u, Px=Px, Ax=Ax)
        res = s.solve(raise_error=False)
        dt = time.perf_counter() - t0
        ok = res.info.status_val in (1, 2) and res.x is not None and np.all(np.isfinite(res.x))
        return QPResult(
            np.array(res.x) if ok else None,
            bool(ok),
            int(res.info.iter),
            dt,
            f"osqp {res.info.status}",
        )


BACKENDS = {"daqp": DAQPBackend, "osqp": OSQPBackend}


def make_backend(name: str) -> QPBackend:
    """A fresh back-end called ``name``; ``ValueError`` naming the valid ones otherwise."""
    try:
        return BACKENDS[name]()
    except KeyError:
        raise ValueError(
            f"unknown QP backend {name!r}; valid backends: {sorted(BACKENDS)}"
        ) from None
