"""The control loop of one env: the schedule's clock, the contacts, the feet and their swings,
the reference, the planning problem, the solve and the expert's forces.

One period of the loop, as :class:`~so3loco.envs.LeggedEnv` runs it:

1. the action's forces come from :attr:`ControlLoop.solution` (the controller's first forces
   ``u₀``) and the limits at the feet (:attr:`ControlLoop.limits`);
2. the fidelity steps the physics with the contacts and the swing paths
   (:attr:`ControlLoop.swing`);
3. :meth:`ControlLoop.advance` takes the new measured state: the schedule's clock (a
   maneuver's retimed by detected touch-down), the reference anchor along the command (its
   lead over the body capped), the touch-downs and lift-offs of the schedule;
4. :meth:`ControlLoop.solve` plans the next problem (:meth:`ControlLoop.plan_problem`) and
   solves it.

The env owns one (``env.unwrapped.loop``); :class:`~so3loco.policies.NMPCExpert` and the tests
read it. Everything an episode accumulates is here and :meth:`ControlLoop.clear` forgets it.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from so3loco.controller import BodyState, Command, ReferenceAnchor, prepare_gait, so3
from so3loco.controller.planner import reference as planner
from so3loco.controller.planner.swing import FlightSwing, SwingPlan, clearing_apex
from so3loco.controller.surface import ForceLimits, plane_limits

from .. import rewards

__all__ = ["ControlLoop"]

SWING_APEX = 0.25
"""Swing apex height, a fraction of the leg length."""
MAX_ANCHOR_OFFSET = 0.3
"""m, the cap on the reference's tangential lead over the body."""
FLIGHT_TUCK = 0.2
"""In a flight each leg is pulled in along itself to this fraction of the leg length (its
angle to the body kept: a leg swung about its hip would take the body's turn from it;
:class:`~so3loco.controller.planner.swing.FlightSwing`)."""
T_TUCK = 0.08
"""s, from lift-off to the tuck in a flight."""
T_REACH = 0.12
"""s, from the tuck to the landing foothold, the last of a flight."""


class ControlLoop:
    """The loop between the measured state and the controller's forces (module docstring).

    Args:
        robot, surface: what the controller plans for.
        schedule: the contact schedule: a gait, or a maneuver's.
        run: the maneuver's run (:class:`~so3loco.envs.loop.maneuver_run.ManeuverRun`), or None.
        controller: solves the problems (``reset``, ``solve``).
        fidelity: the simulation, for the feet (``feet``, ``touchdown``), the reach of a
            step (``max_step``) and whether its feet follow the swing paths.
        foothold_hip: the hip at touch-down in (13): ``"commanded"`` or ``"measured"``.
        height: the nominal COM height (m).
        plan_terrain: the ground the planner sees (and, until the env sets :attr:`terrain`,
            the task's).

    Attributes (the episode's, public): ``t`` (s), ``clock`` (the schedule's time),
    ``state`` (the measured :class:`~so3loco.controller.BodyState`), ``feet (n, 3)``,
    ``contact (n,)``, ``command``, ``anchor`` (the reference's point and heading),
    ``limits`` (the force limits at the feet), ``solution`` (the last solve's, or None).
    """

    def __init__(
        self,
        robot,
        surface,
        schedule,
        run,
        controller,
        fidelity,
        foothold_hip,
        height,
        plan_terrain,
    ):
        self.robot, self.surface, self.schedule, self.run = robot, surface, schedule, run
        self.controller = controller
        self.dt = controller.config.dt
        self.fidelity = fidelity
        self.height = height
        self.plan_spec = planner.PlanSpec(
            robot,
            schedule,
            surface,
            controller.config.horizon,
            self.dt,
            fidelity.max_step,
            foothold_hip,
            plan_terrain,
        )
        """What the planner keeps over the episode (:class:`~so3loco.controller.planner.
        reference.PlanSpec`); setting :attr:`plan_terrain` renews it."""
        self.terrain = plan_terrain
        """The task's ground (what the reference follows); the env sets it with the planner's."""
        self.clear()

    @property
    def foothold_hip(self) -> str:
        """The hip at touch-down in (13), ``"commanded"`` or ``"measured"`` (the spec's)."""
        return self.plan_spec.foothold_hip

    @property
    def plan_terrain(self):
        """The ground the planner sees."""
        return self.plan_spec.terrain

    @plan_terrain.setter
    def plan_terrain(self, terrain) -> None:
        self.plan_spec = dataclasses.replace(self.plan_spec, terrain=terrain)

    def clear(self) -> None:
        """Forget the episode: the clock, feet, contacts, swings, command, reference, solve."""
        n = self.robot.n_legs
        self.t = 0.0
        self.clock = 0.0
        self.feet = np.zeros((n, 3))
        self.contact = np.ones(n, dtype=bool)
        self._swing = SwingPlan(
            np.zeros((n, 3)),
            np.zeros((n, 3)),
            np.zeros(n),
            np.zeros(n),
            self.surface.normal,
            np.full(n, SWING_APEX * self.robot.leg_length),
        )
        self.swing_stale = False
        """Whether the swing feet need aiming before they are shown (see :attr:`swing`)."""
        self._lifted = np.zeros((n, 3))  # each foot at its lift-off, from the COM, body frame
        self.command = Command(0.0, 0.0, 0.0, self.height)
        self.anchor = ReferenceAnchor(np.zeros(3), 0.0)
        self.origin = np.zeros(3)
        self.limits = ForceLimits.of(self.robot, self.surface)
        self.solution = None
        self.state = None
        self._track = None  # (state, (yaw, clock), R_d, v_d, orientation error)

    def prepare(self) -> None:
        """The controller's layouts of the gait's schedules, built now
        (:func:`~so3loco.controller.mpc.base.prepare_gait`). On a plane (or relief the planner
        does not see) every plan's limits are the plane's; a maneuver's schedule and
        per-foothold limits are left to the solves."""
        if self.run is None and not self.plan_terrain.relief:
            limits = plane_limits(self.robot, self.surface)
            prepare_gait(self.controller, self.schedule, limits, self.surface.frame)

    def warm_up(self) -> float:
        """Solve one standing problem now and forget it: the controller's compiled kernels
        are loaded (or, the first time a checkout runs, compiled) before anything is timed.
        Returns the seconds it took. The episode and the controller's workspace are cleared
        after it; the layouts it built stay (caches)."""
        import time

        if self.run is not None:  # a maneuver's schedule needs its run: its first solve loads
            return 0.0
        t0 = time.perf_counter()
        S = self.surface.frame
        p = np.asarray(self.surface.origin, float) + self.height * S[:, 2]
        self.state = BodyState(S.copy(), np.zeros(3), p, np.zeros(3))
        self.set_feet(self.surface.project(p + self.robot.hip_array @ S.T))
        self.anchor = ReferenceAnchor(p, 0.0)
        self.solve()
        self.controller.reset()
        self.clear()
        return time.perf_counter() - t0

    def start(self, state, command: Command, point: np.ndarray) -> None:
        """Begin an episode at ``state`` (the fidelity already reset there) with ``command``
        and the reference at ``point``: the feet read, the first contacts, their swings."""
        self.state = state
        self.command = command
        self.set_feet(self.fidelity.feet())
        self.anchor = ReferenceAnchor(point, 0.0)
        self.origin = point
        if self.run is not None:
            self.run.reset(point)
        self.contact = self.schedule.contact_at(self.clock)
        self.lift_off(~self.contact)

    # -- the reference and the command ----------------------------------------------------
    def switch_command(self, command: Command) -> None:
        self.command = command
        self._track = None  # the desired velocity of the current state changed

    def tracking(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(R_d, v_d, Log(R_dᵀ R))`` of the current state, computed once per state: the
        command's, moved onto the ground under the hips over a relief (the task's ground,
        :attr:`terrain`, whatever the planner sees), or the maneuver's."""
        return self._tracked()[:3]

    def desired_point(self) -> np.ndarray:
        """Where the reference puts the COM now ``(3,)``: the anchor, raised onto the ground
        under the hips over a relief (:meth:`tracking`)."""
        return self._tracked()[3]

    def _tracked(self):
        cached = self._track
        key = (self.anchor.yaw, self.clock)
        if cached is None or cached[0] is not self.state or cached[1] != key:
            p_d = self.anchor.p
            if self.run is not None:
                R_d, v_d = self.run.desired()
                err = so3.log(R_d.T @ self.state.R)
            elif self.terrain.relief:
                ref = planner.reference_trajectory(
                    self.surface,
                    self.anchor,
                    self.command,
                    1,
                    self.dt,
                    self.terrain,
                    self.robot.hip_array,
                    self.state.p,
                )
                R_d, v_d, p_d = ref.R[0], ref.v[0], ref.p[0]
                err = so3.log(R_d.T @ self.state.R)
            else:
                R_d, v_d, err = planner.tracking(
                    self.surface, self.anchor.yaw, self.command, self.state.R
                )
            cached = (self.state, key, R_d, v_d, err, p_d)
            self._track = cached
        return cached[2:]

    def errors(self) -> dict[str, float]:
        """Tracking errors of the current state: velocity (m/s), orientation (rad), position
        (m)."""
        s = self.state
        _, v_d, err = self.tracking()
        e = rewards.tracking_errors(s.v, v_d, err, s.p, np.asarray(self.desired_point(), float))
        return {"velocity": float(e[0]), "orientation": float(e[1]), "position": float(e[2])}

    def phase(self) -> float:
        """The gait phase of the schedule's clock (rad)."""
        return 2 * np.pi * ((self.clock / self.schedule.period) % 1.0)

    # -- one period -------------------------------------------------------------------------
    def advance(self, state) -> None:
        """The period ended at the measured ``state`` (``t`` already advanced): the clock,
        the reference, the touch-downs and lift-offs."""
        self.state = state
        if self.run is None:
            self.clock = self.t
            planner.advance_anchor(self.anchor, self.surface, self.command, self.dt)
            planner.follow_anchor(self.anchor, self.surface, state.p, MAX_ANCHOR_OFFSET)
        else:
            self.run.advance(state)
            self.clock = self.run.clock
            self.anchor.p = self.run.point()
        new = self.schedule.contact_at(self.clock)
        touchdown = np.nonzero(new & ~self.contact)[0]
        if touchdown.size:
            self.fidelity.touchdown(touchdown, self.foothold(touchdown, np.zeros(touchdown.size)))
        self.set_feet(self.fidelity.feet())
        lift = ~new & self.contact
        self.contact = new
        self.lift_off(lift)

    def plan_problem(self):
        """The MPC problem of the current state (what :meth:`solve` hands the controller)."""
        run = self.run
        return planner.plan(
            self.plan_spec,
            self.clock,
            self.state,
            self.feet,
            self.anchor,
            self.command,
            None if run is None else run.reference(self.plan_spec.horizon),
            None if run is None else run.steps,
        )

    def solve(self):
        """Plan and solve the current state's problem; the :class:`~so3loco.controller.
        Solution`, kept as :attr:`solution`."""
        self.solution = self.controller.solve(self.state, self.plan_problem())
        return self.solution

    def expert_forces(self) -> np.ndarray:
        """The controller's first forces ``u₀ (n, 3)`` at the current state (solving it if
        this state has no solution yet)."""
        return (self.solution if self.solution is not None else self.solve()).u0

    def expert_action(self) -> np.ndarray:
        """The controller's first forces in the ``"grf"`` action space (swing legs 0)."""
        a = self.limits.to_unit(self.expert_forces())
        a[~self.contact] = 0.0
        return a.reshape(-1).astype(np.float32)

    # -- the feet -------------------------------------------------------------------------
    def foothold(self, legs: np.ndarray, lead: np.ndarray) -> np.ndarray:
        """Footholds (13) of ``legs`` for touch-downs ``lead (len(legs),)`` seconds from now."""
        steps = rotations = None
        if self.run is not None:  # a turning maneuver's steps replace the rotations
            steps = self.run.steps(legs, lead)
            rotations = self.run.rotations(lead) if steps is None else None
        return planner.touchdown_footholds(
            self.robot,
            self.surface,
            self.state,
            self.anchor,
            self.command,
            self.schedule.t_stance,
            legs,
            lead,
            self.plan_spec.foothold_hip,
            self.plan_spec.max_step,
            rotations,
            self.plan_terrain,
            steps,
        )

    def set_feet(self, feet: np.ndarray) -> None:
        """The feet, and the force limits of the actions at them: in the contact frame of the
        ground the planner sees under each foot, as its plan's first step has them."""
        self.feet = feet
        self.limits = self.plan_terrain.force_limits(self.robot, feet)

    def lift_off(self, legs: np.ndarray) -> None:
        """Start swings: from the current foot positions, landing at the next stance."""
        idx = np.nonzero(legs)[0]
        if idx.size == 0:
            return
        sw = self._swing
        sw.start[idx] = self.feet[idx]
        self._lifted[idx] = (self.feet[idx] - self.state.p) @ self.state.R
        sw.t_lift[idx] = self.t
        sw.t_land[idx] = self.t + self.schedule.time_to_touchdown(self.clock)[idx]
        self.plan_swing()

    @property
    def swing(self) -> SwingPlan | FlightSwing:
        """The swing feet's paths, aimed at their footholds (13). A fidelity whose feet only
        show them (``follows_swing`` False: the SRB's massless feet) has them aimed when
        asked, from the state then, not every step. In a maneuver's flight, where the
        fidelity's feet follow them, the feet go with the body, tucked, and reach for the
        footholds at the end (:class:`~so3loco.controller.planner.swing.FlightSwing`)."""
        if self.swing_stale:
            self.aim_swing()
        return self.followed_swing()

    def followed_swing(self) -> SwingPlan | FlightSwing:
        """The paths the fidelity runs this period with: :attr:`swing` as last aimed (each
        period by :meth:`plan_swing` where the fidelity follows it; the SRB's are not used)."""
        if self.run is None or not self.fidelity.follows_swing:
            return self._swing
        if not self.run.maneuver.airborne(self.clock):
            return self._swing
        s = self.state
        hips = self.robot.hip_array
        leg = self._lifted - hips  # each leg pulled in along itself: it does not swing
        reach = np.maximum(np.linalg.norm(leg, axis=1, keepdims=True), 1e-9)
        tucked = hips + leg * (FLIGHT_TUCK * self.robot.leg_length / reach)
        return FlightSwing(
            self._swing, s.R, s.w, s.p, s.v, self.t, self._lifted, tucked, T_TUCK, T_REACH
        )

    def pushing_off(self) -> bool:
        """True in a maneuver's last stance before a flight: the state read at the end of
        such a period turns at the whole robot's rate (the fidelity's ``read_state``), the
        rate the flight will keep once the legs tuck and turn with the trunk."""
        return self.run is not None and self.run.maneuver.before_flight(self.clock)

    def plan_swing(self) -> None:
        """Re-aim the swinging feet now where the fidelity follows them, else when asked."""
        if self.fidelity.follows_swing:
            self.aim_swing()
        else:
            self.swing_stale = True

    def aim_swing(self) -> None:
        """Re-aim every swinging foot at its foothold (13) from the current state."""
        self.swing_stale = False
        idx = np.nonzero(~self.contact)[0]
        if idx.size:
            sw = self._swing
            sw.target[idx] = self.foothold(idx, np.maximum(sw.t_land[idx] - self.t, 0.0))
            base = SWING_APEX * self.robot.leg_length
            sw.apex[idx] = clearing_apex(self.plan_terrain, sw.start[idx], sw.target[idx], base)
