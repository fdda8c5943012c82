"""What every controller is: the protocol, the solution it returns, and the registry.

A controller is an immutable model and settings (the robot, the horizon, the weights) plus a
per-episode workspace (the last plan for the warm start, the QP solver's warm start, layout
caches). ``reset()`` clears the workspace, so a reset controller solves every later problem
bit-for-bit as a freshly made one does. ``solve(state, problem)`` turns the measured state and
the planner's :class:`~so3loco.controller.problem.MPCProblem` into a :class:`Solution`.

Controllers by name (:data:`CONTROLLERS`, :func:`make_controller`):

| name         | class       | settings          | model                                   |
|--------------|-------------|-------------------|-----------------------------------------|
| "nmpc"       | `NMPC`      | `NMPCConfig`      | SRB on SO(3), proximal Gauss-Newton     |
|              |             |                   | (the default)                           |
| "convex_mpc" | `ConvexMPC` | `ConvexMPCConfig` | Euler angles linearised, one QP a step  |

Each is one implementation in compiled kernels; ``"nmpc_numba"`` and ``"convex_mpc_numba"``
(:data:`CONTROLLER_ALIASES`), the names of the compiled twins that earlier versions kept
beside numpy references, still name them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numba import njit

from ..dynamics import ROTATION_TOL, BodyState, Trajectory
from ..problem import MPCProblem
from ..robots import Robot
from ..surface import project_into

__all__ = [
    "MPCSettings",
    "Workspace",
    "force_reference",
    "shifted_warm_start",
    "force_reference_of",
    "warm_start_of",
    "Controller",
    "Solution",
    "CONTROLLERS",
    "register_controller",
    "make_controller",
    "prepare_gait",
    "default_settings",
    "DEFAULT_CONTROLLER",
    "CONTROLLER_ALIASES",
]


@dataclass
class Solution:
    """Result of one solve.

    Attributes:
        u0: first control, forces ``(n_legs, 3)`` (world, N): the force each foot exerts on
            the robot (the ground's reaction; a leg applies ``τ = −J_footᵀ u0``), zero for
            a swing leg.
        forces: planned forces ``(N, n_legs, 3)`` (world, N), on the robot likewise.
        states: planned trajectory, steps 0..N.
        iterations: iterations taken (1 for a single-QP controller).
        status: "converged", "max_iterations", "line_search_stalled", "qp_failed (...)" or
            "nonfinite_fallback (...)".
        cost: the controller's own objective at the returned plan.
        qp_ms, total_ms: time in the QP solver and in the whole solve (ms).
        fallback: True when the shifted last plan was returned because a solve failed.
        qp_iterations: QP solver iterations, one entry per QP solved.
        controller: the registry name of the controller that solved.
    """

    u0: np.ndarray
    forces: np.ndarray
    states: Trajectory
    iterations: int
    status: str
    cost: float
    qp_ms: float
    total_ms: float
    fallback: bool = False
    qp_iterations: list = field(default_factory=list)
    controller: str = ""

    def stats(self, timing: bool = False) -> dict[str, Any]:
        """The scalar statistics an env reports in ``info``; wall-clock times only with
        ``timing`` (they differ run to run, so a deterministic ``info`` leaves them out)."""
        out = {
            "controller": self.controller,
            "iterations": self.iterations,
            "status": self.status,
            "cost": self.cost,
            "fallback": self.fallback,
        }
        if timing:
            out["solve_ms"] = self.total_ms
            out["qp_ms"] = self.qp_ms
        return out


class Workspace:
    """What one episode accumulates in a controller: the last plan and the QP back-end (its
    warm starts).

    ``last (N, n_legs, 3)``: the previous solve's forces, shifted into the next warm start or
    the fallback. (Layouts of contact schedules are the solver's, not an episode's: each is
    a function of its schedule and limits alone, so they outlive a reset.)
    """

    def __init__(self, backend) -> None:
        self.backend = backend
        self.last: np.ndarray | None = None

    def clear(self) -> None:
        """Forget the episode: the last plan and the back-end's warm starts."""
        self.last = None
        reset = getattr(self.backend, "reset", None)
        if reset is not None:
            reset()


FORCE_REFERENCES = ("weight", "zero")


FIELD_RANGES: dict[str, tuple[str, float, float, bool]] = {
    "horizon": ("int", 1, 10_000, False),
    "dt": ("float", 0.0, 10.0, True),
    "q_phi": ("weights", 0.0, 1e12, False),
    "q_w": ("weights", 0.0, 1e12, False),
    "q_p": ("weights", 0.0, 1e12, False),
    "q_v": ("weights", 0.0, 1e12, False),
    "r_force": ("weights", 0.0, 1e12, True),
    "max_iterations": ("int", 1, 10_000, False),
    "tolerance": ("float", 0.0, 1e12, False),
    "armijo": ("float", 0.0, 1.0, True),
    "backtrack": ("float", 0.0, 1.0, True),
    "max_backtracks": ("int", 0, 10_000, False),
}
"""Each numeric settings field's kind and range ``(kind, low, high, open)``: ``"int"`` (an
integer, not a bool, ``low ≤ x ≤ high``), ``"float"`` (a finite real; ``open``: ``low < x <
high``, else ``low ≤ x ≤ high``), ``"weights"`` (three such reals, one per axis; ``open``:
each ``> low``). What the compiled kernels read is checked here, when the settings are made:
they read three weights an axis and do no bounds check."""


def check_fields(settings) -> None:
    """``TypeError``/``ValueError`` naming the first field of ``settings`` (a dataclass) that
    is not of its kind and range in :data:`FIELD_RANGES`; the fields' values are normalised
    (ints stay ints, weights become tuples of floats)."""
    import math
    from dataclasses import fields as fields_of
    from numbers import Integral, Real

    def real(name, x):
        if isinstance(x, bool) or not isinstance(x, Real):
            raise TypeError(f"{name} must be a real number, got {x!r}")
        if not math.isfinite(float(x)):
            raise ValueError(f"{name} must be finite, got {x!r}")
        return float(x)

    for f in fields_of(settings):
        rule = FIELD_RANGES.get(f.name)
        if rule is None:
            continue
        kind, low, high, open_ = rule
        value = getattr(settings, f.name)
        if kind == "int":
            if isinstance(value, bool) or not isinstance(value, Integral):
                raise TypeError(f"{f.name} must be an integer, got {value!r}")
            if not low <= value <= high:
                raise ValueError(f"{f.name} must be in [{low}, {high}], got {value!r}")
            object.__setattr__(settings, f.name, int(value))
        elif kind == "float":
            x = real(f.name, value)
            inside = low < x < high if open_ else low <= x <= high
            if not inside:
                bounds = f"({low}, {high})" if open_ else f"[{low}, {high}]"
                raise ValueError(f"{f.name} must be in {bounds}, got {value!r}")
            object.__setattr__(settings, f.name, x)
        else:
            if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
                raise TypeError(f"{f.name} must be 3 weights (x, y, z), got {value!r}")
            if len(value) != 3:
                raise ValueError(
                    f"{f.name} must hold 3 weights (x, y, z), got {len(value)}: {value!r}"
                )
            xs = tuple(real(f"{f.name}[{k}]", x) for k, x in enumerate(value))
            least = "> 0" if open_ else ">= 0"
            if any((x <= low) if open_ else (x < low) for x in xs) or max(xs) > high:
                raise ValueError(
                    f"{f.name}: each weight must be {least} and <= {high:g}, got {value!r}"
                )
            object.__setattr__(settings, f.name, xs)


@dataclass(frozen=True)
class MPCSettings:
    """What every controller's settings share, so that a comparison is on equal terms.

    Defaults are Table I's with the R̃ of :mod:`so3loco.controller.mpc.nmpc`'s docstring.
    """

    horizon: int = 12
    """N, steps in the horizon."""
    dt: float = 0.025
    """Δt (s), also the control period."""
    q_phi: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """weight on the orientation error (Log(R_dᵀR) for the NMPC, Euler angles for the convex
    MPC)."""
    q_w: tuple[float, float, float] = (1e-2, 1e-2, 1e-2)
    q_p: tuple[float, float, float] = (1.0, 1.0, 50.0)
    q_v: tuple[float, float, float] = (1e-1, 1e-1, 1e-3)
    r_force: tuple[float, float, float] = (1e-6, 1e-6, 1e-6)
    """R̃ per force axis (1/N²), applied in the world frame."""
    force_reference: str = "weight"
    """u_d: "weight" spreads the weight's impulse over the horizon's stance pairs,
    u_d = −m g N / n_stance per stance foot; "zero" is the paper's u_d = 0."""
    backend: str = "daqp"
    """QP solver: "daqp" or "osqp"."""

    def __post_init__(self) -> None:
        from . import qp as qpmod

        check_fields(self)
        if self.backend not in qpmod.BACKENDS:
            raise ValueError(
                f"unknown QP backend {self.backend!r}; valid backends: {sorted(qpmod.BACKENDS)}"
            )
        if self.force_reference not in FORCE_REFERENCES:
            raise ValueError(
                f"unknown force_reference {self.force_reference!r}; valid: {list(FORCE_REFERENCES)}"
            )


@njit(cache=True)
def force_reference_of(contact, weight, spread):
    """u_d ``(N, n_legs, 3)``: zero (the paper's), or with ``spread`` the weight's impulse
    spread over the horizon's stance pairs, ``−m g N / n_stance`` on each.

    ``contact (N, n_legs)`` bool; ``weight (3,)`` is ``−m g`` (world, N): the force that holds
    the body up.
    """
    n, n_legs = contact.shape
    F_d = np.zeros((n, n_legs, 3))
    n_pairs = 0
    for k in range(n):
        for i in range(n_legs):
            n_pairs += contact[k, i]
    if spread and n_pairs:
        for k in range(n):
            for i in range(n_legs):
                if contact[k, i]:
                    for j in range(3):
                        F_d[k, i, j] = weight[j] * n / n_pairs
    return F_d


@njit(cache=True)
def warm_start_of(last, contact, weight, frames, mu, fn_min, fn_max, f_pull):
    """The warm start of a solve, ``(N, n_legs, 3)``.

    ``last (N, n_legs, 3)`` shifted by one step (its last step repeated); a foot whose entry
    is zero, or every foot when ``last`` has another shape (no last plan), gets the stance
    legs' share of ``weight (3,)``; then projected onto (14) (:func:`~.surface.project_into`),
    and zero on swing feet (15). ``frames (N·n_legs, 3, 3)``, ``fn_min``, ``f_pull
    (N·n_legs,)``: each contact point's limits, row-major in (k, leg)
    (:meth:`ForceLimits.points <.surface.ForceLimits.points>`).
    """
    n, n_legs = contact.shape
    F = np.zeros((n, n_legs, 3))
    have_last = last.shape[0] == n and last.shape[1] == n_legs
    f = np.empty(3)
    for k in range(n):
        count = 0
        for i in range(n_legs):
            count += contact[k, i]
        count = max(count, 1)
        src = min(k + 1, n - 1)
        for i in range(n_legs):
            if not contact[k, i]:
                continue
            fresh = True
            if have_last:
                for j in range(3):
                    f[j] = last[src, i, j]
                    if f[j] != 0.0:
                        fresh = False
            if fresh:
                for j in range(3):
                    f[j] = weight[j] / count
            p = k * n_legs + i
            project_into(f, frames[p], mu, fn_min[p], fn_max, f_pull[p], F[k, i])
    return F


NO_PLAN = np.zeros((0, 0, 3))
"""The warm start's "no last plan"."""


def force_reference(contact: np.ndarray, weight: np.ndarray, mode: str) -> np.ndarray:
    """u_d ``(N, n_legs, 3)`` (:func:`force_reference_of`), ``mode`` "weight" or "zero"."""
    contact = np.ascontiguousarray(contact, dtype=bool)
    return force_reference_of(contact, np.asarray(weight, dtype=float), mode == "weight")


@njit(cache=True)
def is_rotation(R, tol):
    """``max |RᵀR − I| <= tol`` and ``det R > 0``."""
    for a in range(3):
        for b in range(3):
            dot = R[0, a] * R[0, b] + R[1, a] * R[1, b] + R[2, a] * R[2, b]
            if abs(dot - (1.0 if a == b else 0.0)) > tol:
                return False
    det = (
        R[0, 0] * (R[1, 1] * R[2, 2] - R[1, 2] * R[2, 1])
        - R[0, 1] * (R[1, 0] * R[2, 2] - R[1, 2] * R[2, 0])
        + R[0, 2] * (R[1, 0] * R[2, 1] - R[1, 1] * R[2, 0])
    )
    return det > 0.0


@njit(cache=True)
def all_rotations(Rs, tol):
    """True when every ``Rs[k] (3, 3)`` is a rotation (:func:`is_rotation`)."""
    for k in range(Rs.shape[0]):
        if not is_rotation(Rs[k], tol):
            return False
    return True


@njit(cache=True)
def all_finite(R, w, p, v, lever, footholds, Rd, wd, pd, vd):
    """True when every entry of the state and the problem is finite."""
    for a in (
        R.ravel(),
        w,
        p,
        v,
        lever.ravel(),
        footholds.ravel(),
        Rd.ravel(),
        wd.ravel(),
        pd.ravel(),
        vd.ravel(),
    ):
        for x in a:
            if not np.isfinite(x):
                return False
    return True


def checked_state(state: BodyState, problem: MPCProblem, n_legs: int, horizon: int) -> tuple:
    """``(R, w, p, v)`` of ``state`` as float64 arrays, after one compiled pass over the state
    and the problem (shapes, finite entries, R a rotation); where it fails, the checks that
    name the field raise (``BodyState.check_finite``, ``MPCProblem.validate``)."""
    f64 = np.ascontiguousarray
    ref = problem.reference
    R0, w0, p0, v0 = (f64(x, dtype=float) for x in (state.R, state.w, state.p, state.v))
    if (
        problem.contact.shape != (horizon, n_legs)
        or R0.shape != (3, 3)
        or not (w0.shape == p0.shape == v0.shape == (3,))
        or not all_finite(
            R0, w0, p0, v0, problem.lever, problem.footholds, ref.R, ref.w, ref.p, ref.v
        )
        or not is_rotation(R0, ROTATION_TOL)
        or not all_rotations(ref.R, ROTATION_TOL)
        or not problem.limits.valid()
    ):
        state.check_finite()
        problem.validate(n_legs, horizon)
    return R0, w0, p0, v0


def shifted_warm_start(last: np.ndarray | None, problem: MPCProblem, weight: np.ndarray):
    """The warm start (:func:`warm_start_of`) for ``problem`` from the last plan (None:
    none), ``(N, n_legs, 3)``."""
    contact = np.ascontiguousarray(problem.contact, dtype=bool)
    lim = problem.limits
    fn_min, f_pull, frames = lim.points(contact.shape)
    last = NO_PLAN if last is None else np.ascontiguousarray(last, dtype=float)
    weight = np.asarray(weight, dtype=float)
    return warm_start_of(last, contact, weight, frames, lim.mu, fn_min, lim.fn_max, f_pull)


@runtime_checkable
class Controller(Protocol):
    """``reset()`` clears the per-episode workspace; ``solve`` plans from a state."""

    name: str
    robot: Robot
    config: Any  # has ``horizon`` (steps) and ``dt`` (s, the control period)

    def reset(self) -> None: ...

    def solve(self, state: BodyState, problem: MPCProblem) -> Solution: ...


CONTROLLERS: dict[str, tuple[type, type]] = {}
"""Registry name -> (controller class, settings class)."""

DEFAULT_CONTROLLER = "nmpc"
"""What an env and the command line use unless told: the NMPC on SO(3)."""

CONTROLLER_ALIASES = {"nmpc_numba": "nmpc", "convex_mpc_numba": "convex_mpc"}
"""Names that earlier versions gave a compiled twin of a controller, and the controller each
names now (the one implementation)."""


def register_controller(name: str, cls: type, config_cls: type) -> None:
    """Make ``cls(robot, config)`` available as ``make_controller(name, ...)``."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"a controller name must be a non-empty string, got {name!r}")
    CONTROLLERS[name] = (cls, config_cls)


def default_settings(name: str, surface=None, gait=None, **overrides):
    """The settings of controller ``name`` on ``surface`` and ``gait``: its defaults, the
    surface's Q̃_p where it defines one, the gait's force reference u_d where it has one,
    then ``overrides`` (settings fields by name)."""
    name = CONTROLLER_ALIASES.get(name, name)
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; valid controllers: {sorted(CONTROLLERS)}")
    fields = {}
    if surface is not None and surface.q_p is not None:
        fields["q_p"] = tuple(float(q) for q in surface.q_p)
    if getattr(gait, "force_reference", None) is not None:
        fields["force_reference"] = gait.force_reference
    fields.update(overrides)
    return CONTROLLERS[name][1](**fields)


def make_controller(spec, robot: Robot, config=None, surface=None, gait=None) -> Controller:
    """A controller from a registry name (with optional settings) or a controller object.

    ``spec`` a name of :data:`CONTROLLERS` builds ``cls(robot, config)``; ``config`` must then
    be that controller's settings class, or None for its defaults, with the position weight
    ``surface.q_p`` where a ``surface`` defining one is given (the wall's, section V-C) and
    the ``gait``'s force reference (:func:`default_settings`). A
    controller object is returned as it is (``config`` must be None) after checking it
    controls ``robot``.
    """
    if isinstance(spec, str):
        spec = CONTROLLER_ALIASES.get(spec, spec)
        if spec not in CONTROLLERS:
            raise ValueError(
                f"unknown controller {spec!r}; valid controllers: {sorted(CONTROLLERS)}"
            )
        cls, config_cls = CONTROLLERS[spec]
        if config is not None and not isinstance(config, config_cls):
            raise TypeError(
                f"controller {spec!r} takes settings of type {config_cls.__name__}, "
                f"got {type(config).__name__}"
            )
        if config is None:
            config = default_settings(spec, surface, gait)
        return cls(robot, config)
    if isinstance(spec, Controller):
        if config is not None:
            raise ValueError(
                "pass settings either inside the controller object or by name, not both"
            )
        if spec.robot.n_legs != robot.n_legs:
            raise ValueError(
                f"controller {spec.name!r} was built for {spec.robot.n_legs} legs, "
                f"the robot {robot.name!r} has {robot.n_legs}"
            )
        return spec
    raise TypeError(
        f"controller must be a name in {sorted(CONTROLLERS)} or an object with name, robot, "
        f"config, reset() and solve(); got {type(spec).__name__}"
    )


def prepare_gait(controller, gait, limits, surface_frame) -> None:
    """Have ``controller`` build the layouts of ``gait``'s schedules over its horizon
    (:meth:`Gait.windows <so3loco.controller.planner.gaits.Gait.windows>`) under ``limits`` now,
    where it keeps layouts (a ``prepare`` method): a solve that meets a schedule first
    builds its layout, at the cost of a few solves."""
    prepare = getattr(controller, "prepare", None)
    if prepare is not None:
        cfg = controller.config
        prepare(gait.windows(cfg.horizon, cfg.dt), limits, surface_frame)
