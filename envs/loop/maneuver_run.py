"""A maneuver run by an env: its clock, retimed by detected touch-down, and what its
reference tells the planner.

A :class:`~so3loco.controller.planner.maneuvers.Maneuver` is data relative to where it starts; a
:class:`ManeuverRun` is one episode of it in an env. It holds the start (``origin``), the
schedule's clock and how long the clock has waited for a touch-down, and answers, in the
surface frame S of the env:

    reference(horizon)      R_d, w_d, p_d, v_d at the clock and the horizon's steps
    rotations(lead)         R_d ``lead`` s from now (the touch-down orientations)
    steps(lead)             a turning maneuver's reference at mid-stance (footholds by ray)
    desired()               R_d, v_d now (tracking errors, reward, observation)
    point()                 p_d now (the reference anchor)
    advance(state)          the clock after a period (:meth:`Maneuver.retime`); at each
                            touch-down after a flight the reference moves over the COM
                            along the surface (:meth:`land_at`)
"""

from __future__ import annotations

import numpy as np

from so3loco.controller import BodyState, Maneuver, Reference, StepReference, Surface

__all__ = ["ManeuverRun"]


class ManeuverRun:
    """One episode of ``maneuver`` on ``surface`` at control period ``dt`` (module docstring).

    ``max_wait``: the seconds the schedule may wait past a planned touch-down.
    """

    def __init__(self, maneuver: Maneuver, surface: Surface, dt: float, max_wait: float):
        self.maneuver = maneuver
        self.surface = surface
        self.dt = dt
        self.max_wait = max_wait
        self.reset(np.zeros(3))

    def reset(self, origin: np.ndarray) -> None:
        """A new episode starting at ``origin (3,)`` (world)."""
        self.origin = np.asarray(origin, dtype=float)
        self.clock = 0.0
        self.held = 0.0  # seconds the schedule has waited for a touch-down

    def _at(self, times) -> tuple:
        return self.maneuver.reference(self.surface.frame, self.origin, times)

    def reference(self, horizon: int) -> Reference:
        """The reference at the clock and the next ``horizon`` control periods."""
        return Reference(*self._at(self.clock + self.dt * np.arange(horizon + 1)))

    def rotations(self, lead: np.ndarray) -> np.ndarray:
        """R_d ``lead (L,)`` seconds from now, ``(L, 3, 3)``."""
        return self._at(self.clock + np.asarray(lead, dtype=float))[0]

    def steps(self, legs: np.ndarray, lead: np.ndarray) -> StepReference | None:
        """A turning maneuver's reference at the mid-stance of steps ``lead`` s from now
        (:meth:`~so3loco.controller.planner.maneuvers.Maneuver.step_reference`); None otherwise."""
        times = self.clock + np.asarray(lead, dtype=float)
        steps = self.maneuver.step_reference(self.surface.frame, self.clock, times)
        return None if steps is None else StepReference(*steps)

    def desired(self) -> tuple[np.ndarray, np.ndarray]:
        """``(R_d (3, 3), v_d (3,))`` at the clock."""
        R, _, _, v = self._at([self.clock])
        return R[0], v[0]

    def point(self) -> np.ndarray:
        """p_d at the clock, ``(3,)``."""
        return self._at([self.clock])[2][0]

    def advance(self, state: BodyState) -> None:
        """The clock after one period, from the new state: a flight phase lands on a
        detected touch-down and the schedule waits for a late one (:meth:`~so3loco.
        controller.maneuvers.Maneuver.retime`)."""
        n = self.surface.normal
        dt = self.dt
        target = self.clock + dt
        # the feet touch down within the coming period if the ballistic COM gets to the
        # touch-down height by its end (one period is 5 cm of a 2 m/s fall: deciding on the
        # height now would land a period late)
        v_n = float(state.v @ n)
        g_n = float(9.81 * n[2])
        ahead = float(self.surface.height(state.p)) + v_n * dt - 0.5 * g_n * dt**2
        clock = self.maneuver.retime(target, ahead, v_n < 0.0, self.held, self.max_wait)
        if clock < target - 1e-9 and clock < self.clock + 1e-9:
            self.held += dt
        if self._lands(self.clock, clock):
            self.land_at(state.p)
        self.clock = clock

    def _lands(self, before: float, after: float) -> bool:
        """True when the clock passes from a phase with every foot up to one with a foot down."""
        m = self.maneuver
        return m.airborne(before) and m.phase_index(after) != m.phase_index(before)

    def land_at(self, p: np.ndarray) -> None:
        """Move the reference along the surface so that its point is over ``p (3,)`` (the COM
        at touch-down), its height along the normal kept: the feet land under the hips of the
        body where it is, so the stance after a flight is about that support, not about where
        the flight was meant to come down (a push in the air, a take-off a little off)."""
        n = self.surface.normal
        offset = np.asarray(p, dtype=float) - self.point()
        self.origin = self.origin + offset - (offset @ n) * n
