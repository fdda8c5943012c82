"""The NMPC on SO(3): proximal Gauss-Newton (Algorithm 1) over the stance forces.

Cost (1), (4):

    J(U) = Σ_{k=1..N} ½ ‖h(x_k)‖²_Q̃ + Σ_{k=0..N−1} ½ ‖u_k − u_d‖²_R̃

Each iteration linearises (31), (32), (21) around the rollout of the current U, solves the
one constrained GN QP of :mod:`so3loco.controller.qp` for δU (the prox point minus U, (39)),
and takes the Armijo step ``U ← U + t δU`` with ``J(U + tδU) ≤ J(U) + c t ∇Jᵀ δU``; feasible
iterates stay feasible for t ∈ (0, 1]. It stops when ``‖t δU‖₂ ≤ ε`` (N) or at the cap.

Warm start: the last plan shifted by one step; legs entering stance start at their share of
the weight; the result is projected onto the constraints. If a QP fails on the first
iteration the solve returns that shifted plan and says so in ``status``; forces are always
finite.

Weights (Table I): Q̃_φ = 1, Q̃_w = 1e-2, Q̃_p = (1, 1, 50), Q̃_v = (0.1, 0.1, 1e-3). The
printed R̃ = (0.1, 0.1, 1e-3) repeats Q̃_v (NOTES.md); with forces of hundreds of newtons it
swamps every tracking term. R̃ = 1e-6 per N² on every axis is the default, measured against
1e-5 (``so3loco bench weights``, quadruped, 5 seeds × 10 s): trot at 1.5 m/s with 0–100 N
pushes tracks with half the orientation and position RMSE, and standing on four feet holds
still where 1e-5 falls every time: at 1e-5 the optimum shares the torque that holds a COM
offset between normal and lateral foot forces, the lateral share accelerates the body
further off, and the loop diverges.

The paper sets u_d = 0. With a 0.3 s horizon and no terminal cost, a force cost around zero
makes every plan let the body drop at the end of the horizon (the last forces decay to
f_min). The default u_d spreads the weight's impulse over the horizon's stance pairs,
u_d = −m g N / n_stance on every stance foot, so holding still costs nothing;
``force_reference="zero"`` restores the paper's form.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from . import qp as qpmod
from .base import (
    MPCSettings,
    Solution,
    force_reference,
    register_controller,
    shifted_warm_start,
)
from .dynamics import (
    BodyState,
    SRBModel,
    dynamics_jacobians,
    residual,
    residual_jacobian,
    rollout,
)
from .reference import MPCProblem
from .robots import Robot
from .threads import one_blas_thread

__all__ = ["NMPCConfig", "NMPCSolution", "NMPCWorkspace", "NMPC"]


@dataclass(frozen=True)
class NMPCConfig(MPCSettings):
    """Settings of the NMPC: the shared :class:`~so3loco.controller.base.MPCSettings` (Table I
    with the R̃ noted in the module docstring) and Algorithm 1's own."""

    max_iterations: int = 10
    """MAX_ITER of Algorithm 1."""
    tolerance: float = 1.0
    """ε (N): stop when ‖U⁽ᵏ⁺¹⁾ − U⁽ᵏ⁾‖₂ ≤ ε."""
    armijo: float = 1e-4
    backtrack: float = 0.5
    max_backtracks: int = 10
    formulation: str = "condensed"
    """"condensed" or "sparse" (see :mod:`so3loco.controller.qp`)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.formulation not in qpmod.FORMULATIONS:
            raise ValueError(
                f"unknown formulation {self.formulation!r}; valid: {list(qpmod.FORMULATIONS)}"
            )
        if self.max_iterations < 1:
            raise ValueError(f"max_iterations must be >= 1, got {self.max_iterations!r}")

    @property
    def q_diag(self) -> np.ndarray:
        return np.array(self.q_phi + self.q_w + self.q_p + self.q_v, dtype=float)


NMPCSolution = Solution
"""The NMPC's result is the common :class:`~so3loco.controller.base.Solution`."""


class NMPCWorkspace:
    """What one episode accumulates: the last plan and the QP's warm start.

    ``last (N, n_legs, 3)``: the previous solve's forces, shifted into the next warm start.
    (The layouts of the contact schedules are the solver's, not an episode's: each is a
    function of its schedule and limits alone, so they outlive a reset.)
    """

    def __init__(self, backend) -> None:
        self.backend = backend
        self.last: np.ndarray | None = None

    def clear(self) -> None:
        self.last = None
        reset = getattr(self.backend, "reset", None)
        if reset is not None:
            reset()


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
        # contact schedule and limits -> _Layout (index maps, constraint rows): constants of
        # the problem's structure, kept across episodes (a gait repeats a few schedules)
        self._layouts: dict = {}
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

    # -- pieces ---------------------------------------------------------------------------
    def _cost(self, h: np.ndarray, dF: np.ndarray) -> float:
        return 0.5 * float(np.sum(h * h * self._q)) + 0.5 * float(np.sum(dF * dF * self._r))

    def _evaluate(self, x0, F, F_d, prob):
        traj = rollout(self.model, x0, F, prob.lever)
        ref = prob.reference
        h = residual(traj, ref.R, ref.w, ref.p, ref.v)
        return traj, h, self._cost(h, F - F_d)

    def _force_reference(self, contact: np.ndarray) -> np.ndarray:
        """u_d ``(N, n_legs, 3)`` (:func:`~so3loco.controller.base.force_reference`)."""
        weight = -self.robot.mass * self.model.gravity
        return force_reference(contact, weight, self.config.force_reference)

    def _warm_start(self, prob: MPCProblem) -> np.ndarray:
        """:func:`~so3loco.controller.base.shifted_warm_start` from the last plan."""
        weight = -self.robot.mass * self.model.gravity
        return shifted_warm_start(self.workspace.last, prob, weight)

    def prepare(self, contacts: np.ndarray, limits, surface_frame=None) -> None:
        """Build the layouts of the schedules ``contacts (S, N, n_legs)`` under ``limits``
        before the solves that need them (an env knows its gait's: :meth:`Gait.windows
        <so3loco.controller.gaits.Gait.windows>`): a solve meeting a schedule first builds
        its layout, which costs more than the solve. ``surface_frame`` is for the convex
        MPC's interface; the NMPC's layouts do not depend on it."""
        for contact in np.asarray(contacts, dtype=bool):
            self._layout(contact, limits)

    def _layout(self, contact: np.ndarray, limits) -> _Layout:
        key = (self.config.formulation, contact.shape, contact.tobytes(), limits.key())
        layouts = self._layouts
        lay = layouts.get(key)
        if lay is None:
            lay = _Layout(key, contact, limits, self._r)
            layouts[key] = lay
            if len(layouts) > 128:
                layouts.pop(next(iter(layouts)))
        return lay

    # -- Algorithm 1 ----------------------------------------------------------------------
    def solve(self, state: BodyState, problem: MPCProblem) -> Solution:
        """Solve the NMPC from ``state``; raises ``ValueError`` on non-finite input.

        The solve runs on one BLAS thread (:mod:`so3loco.controller.threads`).
        """
        with one_blas_thread:
            return self._solve(state, problem)

    def _solve(self, state: BodyState, problem: MPCProblem) -> Solution:
        t_start = time.perf_counter()
        state.check_finite()
        problem.validate(self.robot.n_legs, self.config.horizon)
        cfg = self.config
        contact = problem.contact
        lay = self._layout(contact, problem.limits)
        stance_k, stance_i, n_u, cols, key = lay.stance_k, lay.stance_i, lay.n_u, lay.cols, lay.key
        r_diag = lay.r_diag
        w_d = problem.reference.w

        F_d = self._force_reference(contact)
        U_d = F_d[stance_k, stance_i].reshape(-1)
        F = self._warm_start(problem)
        warm = F.copy()
        traj, h, cost = self._evaluate(state, F, F_d, problem)
        qp_time = 0.0
        status = "max_iterations"
        iterations = 0
        fallback = False
        qp_iters = []
        for it in range(cfg.max_iterations):
            iterations = it + 1
            if n_u == 0:
                status = "converged"
                break
            Hx = residual_jacobian(traj, h, w_d)
            QHx = Hx * self._q[None, :, None]
            Qpp = np.matmul(np.swapaxes(Hx, 1, 2), QHx)
            qy = np.einsum("kji,kj->ki", QHx, h)
            A, B = dynamics_jacobians(self.model, traj, F, problem.lever)
            Bcat = B[lay.var_k, :, lay.var_col].T  # (12, n_u): ∂f_k/∂u on the stance columns
            B_act = [Bcat[:, sl] for sl in cols]
            U = F[stance_k, stance_i].reshape(-1)
            r_u = (r_diag, r_diag * (U - U_d))
            build = qpmod.build_condensed if cfg.formulation == "condensed" else qpmod.build_sparse
            qp, G = build(key, A, B_act, cols, Qpp, qy, r_u, lay.C, lay.lo, lay.hi, U)
            res = self.workspace.backend.solve(qp)
            qp_time += res.seconds
            qp_iters.append(res.iterations)
            if not res.ok:
                status = f"qp_failed ({res.status})"
                if it == 0:
                    F = warm
                    traj, h, cost = self._evaluate(state, F, F_d, problem)
                    fallback = True
                break
            dU = res.x[:n_u]
            Y = G @ dU if cfg.formulation == "condensed" else res.x[n_u:]
            slope = float(qy.reshape(-1) @ Y + r_u[1] @ dU)
            if slope >= 0.0:
                status = "converged"
                break
            dF = np.zeros_like(F)
            dF[stance_k, stance_i] = dU.reshape(-1, 3)
            t = 1.0
            accepted = False
            for _ in range(cfg.max_backtracks + 1):
                F_try = F + t * dF
                traj_t, h_t, cost_t = self._evaluate(state, F_try, F_d, problem)
                if cost_t <= cost + cfg.armijo * t * slope:
                    accepted = True
                    break
                t *= cfg.backtrack
            if not accepted:
                status = "line_search_stalled"
                break
            F, traj, h, cost = F_try, traj_t, h_t, cost_t
            if t * float(np.linalg.norm(dU)) <= cfg.tolerance:
                status = "converged"
                break

        if not np.all(np.isfinite(F)) or not np.isfinite(cost):
            F = warm
            traj, h, cost = self._evaluate(state, F, F_d, problem)
            fallback = True
            status = f"nonfinite_fallback ({status})"
        self.workspace.last = F.copy()
        total = time.perf_counter() - t_start
        return Solution(
            u0=F[0].copy(),
            forces=F,
            states=traj,
            iterations=iterations,
            status=status,
            cost=cost,
            qp_ms=1e3 * qp_time,
            total_ms=1e3 * total,
            fallback=fallback,
            qp_iterations=qp_iters,
            controller=self.name,
        )


class _Layout:
    """Index maps of one contact schedule: which (k, leg) pairs carry force variables.

    ``var_k, var_col (n_u,)``: step and column of ∂f_k/∂u of each variable; ``cols``: the
    slice of δU of each step; ``C, lo, hi``: the stacked rows of (14), ``(5 n_u/3, n_u)``.
    """

    def __init__(self, key, contact: np.ndarray, limits, r_axis: np.ndarray):
        n = contact.shape[0]
        self.key = key
        self.stance_k, self.stance_i = np.nonzero(contact)  # row-major: k, then leg
        n_f = len(self.stance_k)
        self.n_u = 3 * n_f
        counts = contact.sum(axis=1)
        starts = np.concatenate([[0], np.cumsum(3 * counts)])
        self.cols = [slice(int(starts[k]), int(starts[k + 1])) for k in range(n)]
        self.var_k = np.repeat(self.stance_k, 3)
        self.var_col = (3 * self.stance_i[:, None] + np.arange(3)).ravel()
        self.C, self.lo, self.hi = limits.stacked_rows(self.stance_k, self.stance_i)
        self.r_diag = np.tile(r_axis, n_f)


register_controller(NMPC.name, NMPC, NMPCConfig)
