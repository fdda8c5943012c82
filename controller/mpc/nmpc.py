"""The NMPC on SO(3): proximal Gauss-Newton (Algorithm 1) over the stance forces.

Cost (1), (4):

    J(U) = Σ_{k=1..N} ½ ‖h(x_k)‖²_Q̃ + Σ_{k=0..N−1} ½ ‖u_k − u_d‖²_R̃

Each iteration linearises (31), (32), (21) around the rollout of the current U, solves the
one constrained GN QP of :mod:`so3loco.controller.mpc.qp` for δU (the prox point minus U, (39)),
and takes the Armijo step ``U ← U + t δU`` with ``J(U + tδU) ≤ J(U) + c t ∇Jᵀ δU``; feasible
iterates stay feasible for t ∈ (0, 1]. It stops when ``‖t δU‖₂ ≤ ε`` (N) or at the cap.

Warm start: the last plan shifted by one step; legs entering stance start at their share of
the weight; the result is projected onto the constraints. If a QP fails on the first
iteration the solve returns that shifted plan and says so in ``status``; forces are always
finite.

Weights (Table I): Q̃_φ = 1, Q̃_w = 1e-2, Q̃_p = (1, 1, 50), Q̃_v = (0.1, 0.1, 1e-3). The
printed R̃ = (0.1, 0.1, 1e-3) repeats Q̃_v (docs/paper.md); with forces of hundreds of newtons it
swamps every tracking term. R̃ = 1e-6 per N² on every axis is the default, measured against
1e-5 (``so3loco bench weights``, quadruped, 5 seeds × 10 s): trot at 1.5 m/s with 0–100 N
pushes tracks with half the orientation and position RMSE, and standing on four feet holds
still where 1e-5 falls every time: at 1e-5 the optimum shares the torque that holds a COM
offset between normal and lateral foot forces, the lateral share accelerates the body
further off, and the loop diverges.

One implementation: the whole of Algorithm 1 is one compiled call (:func:`gauss_newton`)
built from the kernels of the model (:mod:`~.dynamics`), the condensing (:func:`~.qp.condense`)
and the warm start (:func:`~.base.warm_start_of`). With DAQP (the default) its C solver is
called from inside (:mod:`~.daqp_c`); a solve's first QP starts cold and each later one from
the active set of the one before (``NMPC.warm_qp``). With another back-end object (OSQP, a
test's), the sparse formulation, or a DAQP whose C layout is not known, the same loop hands
each QP to the back-end in Python (numba's object mode). Under ``NUMBA_DISABLE_JIT=1`` the
same code runs as Python. Compilation is cached on disk; the first use in a fresh checkout
compiles for a few seconds.

The paper sets u_d = 0. With a 0.3 s horizon and no terminal cost, a force cost around zero
makes every plan let the body drop at the end of the horizon (the last forces decay to
f_min). The default u_d spreads the weight's impulse over the horizon's stance pairs,
u_d = −m g N / n_stance on every stance foot, so holding still costs nothing;
``force_reference="zero"`` restores the paper's form.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit, objmode

from ..dynamics import (
    BodyState,
    SRBModel,
    Trajectory,
    evaluate,
    gauss_newton_weights,
    linearize_dynamics,
    residual_jacobians,
)
from ..problem import MPCProblem
from ..robots import Robot
from . import qp as qpmod
from .base import (
    NO_PLAN,
    MPCSettings,
    Solution,
    Workspace,
    checked_state,
    force_reference_of,
    register_controller,
    warm_start_of,
)
from .daqp_c import DAQP_C_API, daqp_settings, daqp_solve_duals, start_active
from .threads import one_blas_thread

__all__ = ["NMPCConfig", "NMPCSolution", "NMPCWorkspace", "NMPC", "gauss_newton"]


@dataclass(frozen=True)
class NMPCConfig(MPCSettings):
    """Settings of the NMPC: the shared :class:`~so3loco.controller.mpc.base.MPCSettings` (Table I
    with the R̃ noted in the module docstring) and Algorithm 1's own."""

    max_iterations: int = 10
    """MAX_ITER of Algorithm 1."""
    tolerance: float = 1.0
    """ε (N): stop when ‖U⁽ᵏ⁺¹⁾ − U⁽ᵏ⁾‖₂ ≤ ε."""
    armijo: float = 1e-4
    backtrack: float = 0.5
    max_backtracks: int = 10
    formulation: str = "condensed"
    """"condensed" or "sparse" (see :mod:`so3loco.controller.mpc.qp`)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.formulation not in qpmod.FORMULATIONS:
            raise ValueError(
                f"unknown formulation {self.formulation!r}; valid: {list(qpmod.FORMULATIONS)}"
            )

    @property
    def q_diag(self) -> np.ndarray:
        return np.array(self.q_phi + self.q_w + self.q_p + self.q_v, dtype=float)


NMPCSolution = Solution
"""The NMPC's result is the common :class:`~so3loco.controller.mpc.base.Solution`."""


NMPCWorkspace = Workspace
"""The NMPC's per-episode workspace is the common
:class:`~so3loco.controller.mpc.base.Workspace`."""


# -- a QP handed to a back-end object from the compiled loop --------------------------------
class _BackendCall:
    """One solve's QP back-end seen from the compiled loop: the back-end, the QP's form and
    sparsity key, and what the back-end said (its last status, its time)."""

    def __init__(self, backend, formulation: str, key) -> None:
        self.backend = backend
        self.formulation = formulation
        self.key = key
        self.status = ""
        self.seconds = 0.0


_CALLS: dict[int, _BackendCall] = {}


def _solve_by_backend(call_id, H, g, C, lo, hi, A, Bu, col_start, Qpp, qy, r_diag, r_lin, U):
    """The QP of one iteration by the back-end of ``_CALLS[call_id]``: ``(δU, ok)``."""
    call = _CALLS[call_id]
    if call.formulation == "condensed":
        CU = C @ U
        qp = qpmod.QP(
            key=call.key, n=len(U), n_u=len(U), q=g, l=lo - CU, u=hi - CU, P_dense=H, A_dense=C
        )
    else:
        qp, _ = qpmod.build_sparse(
            call.key, A, Bu, col_start, Qpp, qy, (r_diag, r_lin), C, lo, hi, U
        )
    res = call.backend.solve(qp)
    call.seconds += res.seconds
    call.status = res.status
    if not res.ok:
        return np.zeros(len(U)), 0, int(res.iterations)
    return np.ascontiguousarray(res.x[: len(U)], dtype=float), 1, int(res.iterations)


@njit(cache=True)
def qp_by_daqp(H, g, C, lo, hi, U, sense, settings, warm_qp):
    """One iteration's QP, ``min ½ δUᵀHδU + gᵀδU s.t. lo ≤ C (U + δU) ≤ hi``, by DAQP's C
    solver; with ``warm_qp`` the rows active at its solution start active in ``sense`` (the
    next QP's warm start). Returns ``(δU, exitflag, iterations)``."""
    CU = C @ U
    dU, lam, flag, qit = daqp_solve_duals(H, g, C, hi - CU, lo - CU, sense, settings)
    if flag >= 1 and warm_qp:
        start_active(sense, lam)
    return dU, flag, qit


@njit(cache=True)
def qp_by_backend(call_id, H, g, C, lo, hi, U, A, Bu, col_start, Qpp, qy, r_diag, r_lin):
    """:func:`qp_by_daqp`'s QP handed to the back-end object ``call_id`` names, in Python
    (numba's object mode): the condensed QP, or the sparse one built from ``A``, ``Bu``,
    ``Qpp``, ``qy``. Returns ``(δU, 1 or 0 for a failure, iterations)``."""
    with objmode(dU="float64[:]", flag="int64", qit="int64"):
        dU, flag, qit = _solve_by_backend(
            call_id, H, g, C, lo, hi, A, Bu, col_start, Qpp, qy, r_diag, r_lin, U
        )
    return dU, flag, qit


# status codes of gauss_newton
_CONVERGED, _MAX_ITER, _STALLED, _QP_FAILED = 0, 1, 2, 3
_STATUS = ("converged", "max_iterations", "line_search_stalled", "qp_failed")


@njit(cache=True)
def gauss_newton(
    R0,
    w0,
    p0,
    v0,
    F,
    F_d,
    lever,
    Rd,
    wd,
    pd,
    vd,
    mass,
    inertia,
    inertia_inv,
    gravity,
    dt,
    q,
    r_axis,
    stance_k,
    stance_i,
    col_start,
    C,
    lo,
    hi,
    r_diag,
    max_iterations,
    tolerance,
    armijo,
    backtrack,
    max_backtracks,
    settings,
    warm_qp,
    call_id,
):
    """Algorithm 1 from the warm start ``F (N, L, 3)``: proximal Gauss-Newton with an Armijo
    line search over the stance forces ``(stance_k[f], stance_i[f])``.

    Each iteration: the rollout's Jacobians (31), (32), (21), the weights (6)–(7), the
    condensed QP (:func:`~.qp.condense`) under the rows ``lo ≤ C (U + δU) ≤ hi`` of (14);
    its solution δU by :func:`qp_by_daqp` (DAQP's C solver, ``call_id < 0``; ``warm_qp``:
    from the previous iteration's active set) or :func:`qp_by_backend` (the back-end object
    ``call_id`` names, in Python); then the step
    ``U ← U + t δU`` with ``J(U + tδU) ≤ J(U) + c t ∇Jᵀ δU``, stopping at ``‖t δU‖ ≤ ε``.

    Returns ``(F, R, w, p, v, cost, iterations, status, exitflag, qp_iterations, fallback)``.
    """
    warm = F.copy()
    R, w, p, v, h, cost = evaluate(
        R0,
        w0,
        p0,
        v0,
        F,
        lever,
        mass,
        inertia,
        inertia_inv,
        gravity,
        dt,
        Rd,
        wd,
        pd,
        vd,
        q,
        F_d,
        r_axis,
    )
    n_f = stance_k.shape[0]
    n_u = 3 * n_f
    m = C.shape[0]
    sense = np.zeros(m, np.int32)
    for j in range(m):
        if lo[j] == hi[j]:
            sense[j] = 5
    U = np.empty(n_u)
    U_d = np.empty(n_u)
    for f in range(n_f):
        for j in range(3):
            U_d[3 * f + j] = F_d[stance_k[f], stance_i[f], j]
    qp_iters = np.zeros(max_iterations, np.int64)
    status = _MAX_ITER
    exitflag = 1
    iterations = 0
    fallback = False
    for it in range(max_iterations):
        iterations = it + 1
        if n_u == 0:
            status = _CONVERGED
            break
        for f in range(n_f):
            for j in range(3):
                U[3 * f + j] = F[stance_k[f], stance_i[f], j]
        r_lin = r_diag * (U - U_d)
        A, Bu = linearize_dynamics(
            R, w, F, lever, inertia, inertia_inv, mass, dt, stance_k, stance_i
        )
        Qpp, qy = gauss_newton_weights(residual_jacobians(R, h, wd), h, q)
        H, g, _ = qpmod.condense(A, Bu, col_start, Qpp, qy, r_diag, r_lin)
        if call_id < 0:
            dU, flag, qit = qp_by_daqp(H, g, C, lo, hi, U, sense, settings, warm_qp)
        else:
            dU, flag, qit = qp_by_backend(
                call_id, H, g, C, lo, hi, U, A, Bu, col_start, Qpp, qy, r_diag, r_lin
            )
        qp_iters[it] = qit
        ok = flag >= 1
        for j in range(n_u):
            if not np.isfinite(dU[j]):
                ok = False
        if not ok:
            status = _QP_FAILED
            exitflag = flag
            if it == 0:
                F = warm
                R, w, p, v, h, cost = evaluate(
                    R0,
                    w0,
                    p0,
                    v0,
                    F,
                    lever,
                    mass,
                    inertia,
                    inertia_inv,
                    gravity,
                    dt,
                    Rd,
                    wd,
                    pd,
                    vd,
                    q,
                    F_d,
                    r_axis,
                )
                fallback = True
            break
        slope = 0.0
        for j in range(n_u):
            slope += g[j] * dU[j]
        if slope >= 0.0:
            status = _CONVERGED
            break
        dF = np.zeros_like(F)
        for f in range(n_f):
            for j in range(3):
                dF[stance_k[f], stance_i[f], j] = dU[3 * f + j]
        t = 1.0
        accepted = False
        for _ in range(max_backtracks + 1):
            F_try = F + t * dF
            R_t, w_t, p_t, v_t, h_t, cost_t = evaluate(
                R0,
                w0,
                p0,
                v0,
                F_try,
                lever,
                mass,
                inertia,
                inertia_inv,
                gravity,
                dt,
                Rd,
                wd,
                pd,
                vd,
                q,
                F_d,
                r_axis,
            )
            if cost_t <= cost + armijo * t * slope:
                accepted = True
                break
            t *= backtrack
        if not accepted:
            status = _STALLED
            break
        F, R, w, p, v, h, cost = F_try, R_t, w_t, p_t, v_t, h_t, cost_t
        if t * np.sqrt(np.sum(dU * dU)) <= tolerance:
            status = _CONVERGED
            break
    return F, R, w, p, v, cost, iterations, status, exitflag, qp_iters[:iterations], fallback


class _Layout:
    """Index maps of one contact schedule: which (k, leg) pairs carry force variables.

    ``stance_k, stance_i (n_f,)``: the step and leg of each force triple, row-major;
    ``col_start (N+1,)``: where step k's variables start in δU; ``C, lo, hi``: the stacked
    rows of (14), ``(5 n_u/3, n_u)``; ``r_diag (n_u,)``: R̃; ``points``: the limits of every
    (k, leg) as the kernels read them (:meth:`ForceLimits.points`); ``force_reference``: u_d
    ``(N, n_legs, 3)`` of the schedule (:func:`~.base.force_reference_of`).
    """

    def __init__(self, key, contact: np.ndarray, limits, r_axis: np.ndarray, weight, spread):
        self.key = key
        self.force_reference = force_reference_of(contact, weight, spread)
        self.stance_k, self.stance_i = np.nonzero(contact)  # row-major: k, then leg
        n_f = len(self.stance_k)
        self.n_u = 3 * n_f
        counts = contact.sum(axis=1)
        self.col_start = np.concatenate([[0], np.cumsum(3 * counts)]).astype(np.int64)
        self.C, self.lo, self.hi = limits.stacked_rows(self.stance_k, self.stance_i)
        self.r_diag = np.tile(r_axis, n_f)
        self.points = limits.points(contact.shape)


class NMPC:
    """The controller: one :meth:`solve` per control period, warm-started from the last.

    The robot, settings and model (11) are fixed at construction; everything a solve leaves
    for the next one lives in :attr:`workspace`, which :meth:`reset` clears.

    Args:
        robot: the robot's mass and inertia define the model (11).
        config: settings; ``config.backend`` names the QP solver.
        backend: an optional QP back-end object overriding ``config.backend``.
    """

    name = "nmpc"

    def __init__(self, robot: Robot, config: NMPCConfig | None = None, backend=None):
        if config is not None and not isinstance(config, NMPCConfig):
            raise TypeError(f"config must be an NMPCConfig, got {type(config).__name__}")
        self.robot = robot
        self.config = config or NMPCConfig()
        self.model = SRBModel(robot.mass, robot.inertia_matrix, self.config.dt)
        backend = backend if backend is not None else qpmod.make_backend(self.config.backend)
        self._q = self.config.q_diag
        self._r = np.array(self.config.r_force, dtype=float)
        self._weight = -robot.mass * self.model.gravity
        self.daqp_settings_buffer = (
            daqp_settings(getattr(backend, "_tol", 1e-7)) if DAQP_C_API else None
        )
        """DAQP's settings struct, as its C solver reads it (None without the C API)."""
        self.warm_qp = True
        """Each Gauss-Newton iteration's QP starts from the previous one's active set (False:
        every QP starts cold). A setting of the solver, not episode state."""
        self.qp_from_python = False
        """Hand every QP to the back-end object in Python, DAQP's too (``bench compiled``
        measures what that costs)."""
        # contact schedule and limits -> _Layout (index maps, constraint rows): constants of
        # the problem's structure, kept across episodes (a gait repeats a few schedules)
        self.layouts: dict = {}
        """Contact schedule (and limits) -> its layout: built once, kept across episodes."""
        self.workspace = NMPCWorkspace(backend)

    @property
    def backend(self):
        """The QP back-end (it lives in the workspace: it holds the QP warm starts)."""
        return self.workspace.backend

    @backend.setter
    def backend(self, backend) -> None:
        self.workspace.backend = backend

    def reset(self) -> None:
        """Clear the workspace (a new episode): the next solve equals a fresh controller's."""
        self.workspace.clear()

    def prepare(self, contacts: np.ndarray, limits, surface_frame=None) -> None:
        """Build the layouts of the schedules ``contacts (S, N, n_legs)`` under ``limits``
        before the solves that need them (an env knows its gait's: :meth:`Gait.windows
        <so3loco.controller.planner.gaits.Gait.windows>`): a solve meeting a schedule first builds
        its layout, which costs more than the solve. ``surface_frame`` is for the convex
        MPC's interface; the NMPC's layouts do not depend on it."""
        for contact in np.asarray(contacts, dtype=bool):
            self._layout(contact, limits)

    def _layout(self, contact: np.ndarray, limits) -> _Layout:
        key = (self.config.formulation, contact.shape, contact.tobytes(), limits.key())
        layouts = self.layouts
        lay = layouts.get(key)
        if lay is None:
            spread = self.config.force_reference == "weight"
            lay = _Layout(key, contact, limits, self._r, self._weight, spread)
            layouts[key] = lay
            if len(layouts) > 128:
                layouts.pop(next(iter(layouts)))
        return lay

    @property
    def compiled_qp(self) -> bool:
        """Whether a solve calls DAQP's C solver from inside the compiled loop (the default
        back-end, condensed, a DAQP of known layout); otherwise the back-end is called from
        Python."""
        return (
            DAQP_C_API
            and not self.qp_from_python
            and isinstance(self.workspace.backend, qpmod.DAQPBackend)
            and self.config.formulation == "condensed"
        )

    def solve(self, state: BodyState, problem: MPCProblem) -> Solution:
        """Solve the NMPC from ``state``; raises ``ValueError`` on non-finite input.

        The solve runs on one BLAS thread (:mod:`so3loco.controller.mpc.threads`).
        """
        with one_blas_thread:
            return self._solve(state, problem)

    def _solve(self, state: BodyState, problem: MPCProblem) -> Solution:
        t_start = time.perf_counter()
        R0, w0, p0, v0 = checked_state(state, problem, self.robot.n_legs, self.config.horizon)
        cfg = self.config
        ref = problem.reference
        contact = problem.contact
        lim = problem.limits
        lay = self._layout(contact, lim)
        fn_min, f_pull, frames = lay.points
        last = self.workspace.last
        F0 = warm_start_of(
            NO_PLAN if last is None else last,
            contact,
            self._weight,
            frames,
            lim.mu,
            fn_min,
            lim.fn_max,
            f_pull,
        )
        F_d = lay.force_reference  # u_d: a function of the schedule alone
        call = None if self.compiled_qp else _BackendCall(self.backend, cfg.formulation, lay.key)
        call_id = -1 if call is None else id(call)
        if call is not None:
            _CALLS[call_id] = call
        try:
            F, R, w, p, v, cost, iterations, code, exitflag, qp_iters, fallback = gauss_newton(
                R0,
                w0,
                p0,
                v0,
                F0,
                F_d,
                problem.lever,
                ref.R,
                ref.w,
                ref.p,
                ref.v,
                self.robot.mass,
                self.model.inertia,
                self.model.inertia_inv,
                self.model.gravity,
                self.model.dt,
                self._q,
                self._r,
                lay.stance_k,
                lay.stance_i,
                lay.col_start,
                lay.C,
                lay.lo,
                lay.hi,
                lay.r_diag,
                cfg.max_iterations,
                cfg.tolerance,
                cfg.armijo,
                cfg.backtrack,
                cfg.max_backtracks,
                self.daqp_settings_buffer if call is None else np.zeros(1),
                self.warm_qp,
                call_id,
            )
        finally:
            _CALLS.pop(call_id, None)
        status = _STATUS[code]
        if code == _QP_FAILED:
            if call is None:
                why = "" if exitflag < 1 else ", non-finite solution"
                status = f"qp_failed (daqp exitflag {exitflag}{why})"
            else:
                status = f"qp_failed ({call.status})"
        if not (math.isfinite(cost) and np.isfinite(F).all()):
            F = F0
            R, w, p, v, _, cost = evaluate(
                R0,
                w0,
                p0,
                v0,
                F,
                problem.lever,
                self.model.mass,
                self.model.inertia,
                self.model.inertia_inv,
                self.model.gravity,
                self.model.dt,
                ref.R,
                ref.w,
                ref.p,
                ref.v,
                self._q,
                F_d,
                self._r,
            )
            fallback = True
            status = f"nonfinite_fallback ({status})"
        self.workspace.last = F.copy()
        return Solution(
            u0=F[0].copy(),
            forces=F,
            states=Trajectory(R, w, p, v),
            iterations=int(iterations),
            status=status,
            cost=float(cost),
            qp_ms=float("nan") if call is None else 1e3 * call.seconds,
            total_ms=1e3 * (time.perf_counter() - t_start),
            fallback=bool(fallback),
            qp_iterations=qp_iters.tolist(),
            controller=self.name,
        )


register_controller(NMPC.name, NMPC, NMPCConfig)
