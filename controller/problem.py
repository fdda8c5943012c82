"""What one MPC solve is given besides the state: the reference and the problem.

The planner (:mod:`so3loco.controller.planner.reference`) writes them; the controllers
(:mod:`so3loco.controller.mpc`) read them. Neither stands above the other: this module is
the contract between them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .dynamics import ROTATION_TOL
from .surface import ForceLimits

__all__ = ["Reference", "MPCProblem"]


@dataclass(frozen=True)
class Reference:
    """Desired states at steps 0..N: R ``(N+1, 3, 3)``, w, p, v ``(N+1, 3)`` (world)."""

    R: np.ndarray
    w: np.ndarray
    p: np.ndarray
    v: np.ndarray


@dataclass(frozen=True)
class MPCProblem:
    """Everything one NMPC solve needs besides the state.

    Attributes:
        contact: stance flags ``(N, n_legs)`` for steps 0..N−1.
        lever: lever arms r_ik ``(N, n_legs, 3)`` (world), zero for swing legs.
        footholds: the foot position used at each (k, i) ``(N, n_legs, 3)``.
        reference: desired states at steps 0..N.
        limits: force limits of the robot on the surface: one frame, or one per (k, i)
            from the terrain under each foothold.
        surface_frame: ``S = [t₁ t₂ n]`` ``(3, 3)``, the frame the reference is written in
            (a surface-frame MPC's state frame); None takes the limits' frame, which must
            then be one frame.
    """

    contact: np.ndarray
    lever: np.ndarray
    footholds: np.ndarray
    reference: Reference
    limits: ForceLimits
    surface_frame: np.ndarray | None = None

    def __post_init__(self) -> None:
        contact = np.asarray(self.contact)
        if contact.ndim != 2:
            raise ValueError(f"contact must be (N, n_legs), got shape {contact.shape}")
        if contact.dtype != bool:
            # 0/1 flags mean what they say; anything else is an error, not fancy indexing
            if not np.all(np.isin(contact, (0, 1))):
                raise ValueError(f"contact must hold stance flags (bool or 0/1), got {contact}")
            contact = contact.astype(bool)
        object.__setattr__(self, "contact", contact)
        n, n_legs = contact.shape
        for name in ("lever", "footholds"):
            shape = np.shape(getattr(self, name))
            if shape != (n, n_legs, 3):
                raise ValueError(f"problem {name} has shape {shape}, expected {(n, n_legs, 3)}")
        if self.surface_frame is None:
            if np.shape(self.limits.frame) != (3, 3):
                raise ValueError(
                    "problem surface_frame is needed when the limits hold a frame per contact "
                    f"point (shape {np.shape(self.limits.frame)})"
                )
            object.__setattr__(self, "surface_frame", np.asarray(self.limits.frame))
        ref = self.reference
        for name, shape in (
            ("R", (n + 1, 3, 3)),
            ("w", (n + 1, 3)),
            ("p", (n + 1, 3)),
            ("v", (n + 1, 3)),
        ):
            if np.shape(getattr(ref, name)) != shape:
                raise ValueError(
                    f"reference {name} has shape {np.shape(getattr(ref, name))}, expected {shape}"
                )

    def validate(self, n_legs: int, horizon: int) -> None:
        """``ValueError`` unless the schedule is ``(horizon, n_legs)`` and every array finite."""
        if self.contact.shape != (horizon, n_legs):
            raise ValueError(
                f"contact schedule has shape {self.contact.shape}, expected {(horizon, n_legs)}"
            )
        for name in ("lever", "footholds"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"problem {name} is not finite")
        for name in ("R", "w", "p", "v"):
            if not np.all(np.isfinite(getattr(self.reference, name))):
                raise ValueError(f"reference {name} is not finite")
        R = np.asarray(self.reference.R, dtype=float)
        gap = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(-2, -1))
        bad = np.nonzero((gap > ROTATION_TOL) | (np.linalg.det(R) <= 0.0))[0]
        if bad.size:
            raise ValueError(
                f"reference R[{bad[0]}] is not a rotation (max |RᵀR − I| = {gap[bad[0]]:.3g}, "
                f"det = {np.linalg.det(R[bad[0]]):.3g})"
            )
        self.limits.check()
