"""What the control loop and the env ask of a simulation: the :class:`Fidelity` protocol.

Two fidelities answer it: :class:`~so3loco.envs.fidelity.srb_fidelity.SRBFidelity` (the
paper's single rigid body, massless feet) and
:class:`~so3loco.envs.fidelity.articulated_fidelity.ArticulatedFidelity` (legs driven by the
leg controller). The env picks one by name (``fidelity=``); nothing else in the env tells
them apart. A fidelity is built as ``Fidelity(robot, surface, physics_dt, terrain=...,
model_file=...)``.
"""

from __future__ import annotations

from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from so3loco.controller import BodyState

__all__ = ["Fidelity"]


@runtime_checkable
class Fidelity(Protocol):
    """A simulated robot on a surface and a terrain (MuJoCo ``model`` and ``data``)."""

    name: ClassVar[str]
    """The fidelity's name, the env argument's value."""
    follows_swing: ClassVar[bool]
    """Whether the feet follow the planned swing paths (legs) or are placed (massless)."""
    model: Any
    data: Any
    max_step: float
    """The farthest a foothold may be planned from its hip (m)."""
    nominal_height: float
    """The standing COM height (m) the reference holds."""
    sampled: dict
    """This episode's randomization draws (``info["privileged"]``)."""

    @staticmethod
    def default_foothold_hip(robot_name: str) -> str:
        """The foothold rule (13) the robot walks with on this fidelity when none is given."""

    def set_terrain(self, terrain) -> None:
        """Draw ``terrain`` into the model (heights, planes) for the next episode."""

    def randomize(self, rng: np.random.Generator, rnd) -> None:
        """Draw this episode's model mismatch from the randomization ``rnd``."""

    def reset(self, state: BodyState, feet: np.ndarray) -> None:
        """Start at ``state`` with the feet at ``feet (n_legs, 3)`` (world)."""

    def read_state(self, whole_body: bool = False) -> BodyState:
        """The trunk's state (the COM of the whole body with ``whole_body``)."""

    def feet(self) -> np.ndarray:
        """The feet's contact points ``(n_legs, 3)`` (world)."""

    def touchdown(self, legs: np.ndarray, targets: np.ndarray) -> None:
        """Legs ``legs`` touch down at ``targets`` (placed feet; legs land by themselves)."""

    def sync_scene(self, contact: np.ndarray, swing) -> None:
        """Bring what is drawn (feet, legs) up to the loop's contacts and swings."""

    def leg_segments(self) -> np.ndarray:
        """The legs as drawn segments, for rendering."""

    def reach_violations(self, state: BodyState, contact: np.ndarray) -> int:
        """Stance legs whose foot is beyond the leg's reach at ``state``."""

    def simulate(
        self, forces: np.ndarray, contact: np.ndarray, swing, push: np.ndarray, n_steps: int
    ) -> bool:
        """Apply ``forces (n_legs, 3)`` at the stance feet and the push wrench ``(6,)`` for
        ``n_steps`` physics steps; False when the physics blew up."""
