"""One Gymnasium environment for every robot, surface and fidelity, with the NMPC inside.

## Description
A legged robot (monopod … quintaped, :mod:`so3loco.controller.robots`) follows a velocity
command on the ground or climbs a wall. Its controller is the NMPC on SO(3) by default, or
any controller of :data:`so3loco.controller.CONTROLLERS` (``controller="convex_mpc"``, the
Euler-angle convex MPC) or a controller object; an agent either commands all leg forces
itself (``action_mode="grf"``) or adds a residual to the controller's forces
(``"residual"``). The residual base, the expert labels and ``info["mpc"]`` all come from
the chosen controller. One env step is one control period of 25 ms: 25 physics steps at 1 kHz.

## Action space
``Box(-1, 1, (3 n_legs,), float32)``, per leg ``(a_t1, a_t2, a_n)`` in the contact surface frame.

* ``"grf"``: ``f_n = f_n,min + (a_n + 1)/2 (f_max − f_n,min)``, ``f_t = a_t μ (f_n + f_pull)``
  (:meth:`ForceLimits.from_unit`), a one-to-one map of the box onto the friction pyramid (14).
* ``"residual"``: ``f = u_MPC + residual_scale · f_max · S a`` (S the surface frame, u_MPC the
  controller's first forces).

Both are then projected onto the contact schedule and the force limits: swing legs get no
force (15), stance legs a force inside (14). Swing legs' entries are ignored.

On articulated ids two joint-level modes act per leg on (abduction, hip, knee)
(:mod:`so3loco.envs.actions`):

* ``"joint_pd"``: joint targets ``q* = q_nom + joint_scale · a`` around the standing pose,
  tracked by ``τ = joint_kp (q* − q) − joint_kd q̇`` at 1 kHz, torque-limited (no controller
  solve; ``info["forces"]`` is zero and so is the reward's force cost).
* ``"joint_residual"``: the controller's forces through the leg controller, plus joint
  torques ``residual_scale · τ_max · a``.

## Observation space
A flat float32 vector of named blocks; ``env.unwrapped.obs_layout`` maps each block's name to
its slice. :mod:`so3loco.envs.observation` lists them: orientation, ang_vel, lin_vel, height,
command, orient_error, pos_error, feet, contact, phase, then the optional blocks of
``obs_blocks`` ("joints" on articulated ids, "last_action", "height_scan": the terrain
around the body).

## Rewards
:mod:`so3loco.envs.rewards`: velocity tracking, orientation, height, force cost, alive; each
weighted term is in ``info["reward_<name>"]`` and they sum to the reward.

## Starting state
Standing at the nominal height over feet under the hips, with uniform noise of ±1 cm in
position, ±0.02 rad in orientation and ±0.05 in velocities. ``reset(options=...)`` sets the
orientation (relative to the surface frame), angular velocity, velocity and command
(:mod:`so3loco.envs.start`), e.g. ``env.reset(seed=0, options={"orientation": (0.6, 0, 0)})``
starts rolled by 0.6 rad.

## Episode end
Terminated on a fall, ``info["fall_reason"]`` one of ``"height_low"``, ``"detached"``,
``"tilted"``, ``"floor"``, ``"nonfinite"`` (each defined in :mod:`so3loco.envs.termination`).
``truncated`` is always False here: the time limit
is the registration's ``max_episode_steps``: 400 steps (10 s) for the SRB ids, 800 (20 s) for
the articulated ones, 100 (2.5 s) for a maneuver (:mod:`so3loco.envs.registry`).

## Arguments
Every argument is keyword-only, declared once in :mod:`so3loco.envs.env_config` (its
default, the values it takes, this table):

{arguments}

## Info
``time``, ``contact``, ``command``, ``push_force`` and ``push_torque`` (the push wrench),
``errors`` (velocity, orientation, position), ``reach_violations`` (stance legs whose foot is
beyond the leg's length from its hip: only the SRB fidelity's massless feet can be),
``forces`` (what acted), the reward terms, and:

* ``mpc``: statistics (controller, iterations, status, cost, fallback, and with
  ``report_timing=True`` the wall-clock solve_ms and qp_ms) of the controller solve whose
  forces acted in this step; only in ``"residual"`` mode (in ``"grf"`` mode the agent's
  forces act) and not at reset. Without timings ``info`` is deterministic for a seed, as
  Gymnasium's ``check_env`` requires.
* ``expert_action`` and ``expert_mpc`` (with ``expert_labels``): the controller's forces at
  the new state in the ``"grf"`` action space, and the statistics of that solve.
* ``privileged`` (with ``privileged_info=True``): what the simulation knows and the policy's
  observation does not, for an asymmetric critic: the sampled randomization (``mass_scale``
  and, on articulated ids, ``leg_mass_scale``, ``friction``, ``motor_strength``), the push
  wrench, ``contact_forces`` (the legs' forces that acted, world frame, ``(n_legs, 3)``) and
  ``height_scan`` (the ``"height_scan"`` block's 77 heights, :mod:`so3loco.envs.observation`).
  It stays in ``info``: SB3 and Gymnasium's wrappers pass ``info`` through untouched, and a
  flat observation keeps working with ``MlpPolicy``. Stack past observations with
  Gymnasium's ``FrameStackObservation`` wrapper.

## Commands
``command=None`` samples a command per episode from the ranges; ``command_interval`` also
resamples it every that many seconds of the episode; ``env.unwrapped.set_command((vx, vy,
yaw_rate))`` sets it at any time, and ``reset(options={"command": ...})`` at a reset. The
reward of a step is against the command in force during it; the observation and the
controller's next solve see the new one.

## Version history
* v0: first release.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from so3loco.controller import (
    BodyState,
    Command,
    ForceLimits,
    ReferenceAnchor,
    make_controller,
    prepare_gait,
    so3,
)
from so3loco.controller.surface import plane_limits
from so3loco.controller.terrain import FlatTerrain

from . import env_config, rewards
from .actions import ACTION_MODES, Actuation
from .arguments import (
    check_int,
    check_vector,
)
from .commands import CommandSource
from .env_arguments import (
    DEFAULT_RANGES,
    FIDELITIES,
    PLANNERS,
    check_env_arguments,
)
from .maneuver_run import ManeuverRun
from .observation import OBS_BOUND, block_starts, finish_observation, height_scan, obs_layout
from .start import parse_start_options, sample_start
from .step_summary import TERMS, summarize
from .swing import SwingPlan, clearing_apex
from .termination import FALL_REASONS
from .terrains import TERRAIN_LEVELS, make_terrain

__all__ = ["LeggedEnv", "ACTION_MODES", "FIDELITIES", "DEFAULT_RANGES"]

_SWING_APEX = 0.25  # swing apex height, a fraction of the leg length
_MAX_ANCHOR_OFFSET = 0.3  # m, cap on the reference's tangential lead over the body
_TERM_WEIGHTS = tuple(rewards.WEIGHTS[name] for name in TERMS)
_REWARD_KEYS = tuple(f"reward_{name}" for name in TERMS)
_MAX_TOUCHDOWN_WAIT = 0.1  # s a maneuver's schedule waits past its planned touch-down


class LeggedEnv(gym.Env):
    """A legged robot with the NMPC on SO(3) inside; the manual is set below as ``__doc__``."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 40}

    def __init__(self, **kwargs):
        # every argument is declared once (envs/env_config.py) and checked before anything
        # is built (envs/env_arguments.py)
        args = check_env_arguments(
            **env_config.check_declared(env_config.bind(kwargs)),
            render_modes=self.metadata["render_modes"],
        )
        self._robot, self._surface = args.robot, args.surface
        self._maneuver, self._gait = args.maneuver, args.schedule
        self._action_mode = args.action_mode
        self._mode = ACTION_MODES[args.action_mode]
        self._expert_labels = args.expert_labels
        self._report_timing = args.report_timing
        self._frame, self._camera_mode = args.frame, args.camera
        self._planner_name = args.planner
        self._obs_blocks, self._privileged = args.obs_blocks, args.privileged_info
        self._commands, self._pushes, self._rand = args.commands, args.pushes, args.randomization
        self._actuation = Actuation(
            self._mode, self._robot.f_max, self._surface.frame, args.residual_scale,
            *args.joint_gains,
        )  # fmt: skip
        self._foothold_hip = args.foothold_hip
        self.render_mode = args.render_mode
        self._controller = make_controller(
            args.controller, self._robot, args.controller_config, self._surface, self._gait
        )
        self._config = self._controller.config
        self._dt = self._config.dt
        self._run = (
            None
            if self._maneuver is None
            else ManeuverRun(self._maneuver, self._surface, self._dt, _MAX_TOUCHDOWN_WAIT)
        )
        physics_dt = args.physics_dt
        self._n_sub = int(round(self._dt / physics_dt))
        if self._n_sub < 1 or abs(self._n_sub * physics_dt - self._dt) > 1e-9:
            raise ValueError(
                f"physics_dt must split the control period {self._dt} s into whole physics "
                f"steps (e.g. 1e-3, 5e-4), got {physics_dt!r}"
            )
        self._terrain_name = args.terrain
        self._terrain_level = args.terrain_level
        self._terrain_aware = args.terrain_aware
        # the model is built with a relief of the kind; each reset draws the episode's
        world = make_terrain(
            args.terrain, args.terrain_level, np.random.default_rng(0), self._surface
        )
        self._fidelity = FIDELITIES[args.fidelity](
            self._robot, self._surface, physics_dt, terrain=world
        )
        self._set_terrain(world)
        self._limits = ForceLimits.of(self._robot, self._surface)  # until the feet are set
        self._height = self._fidelity.nominal_height
        self._weight = self._robot.mass * 9.81
        n = self._robot.n_legs
        self.action_space = spaces.Box(-1.0, 1.0, (3 * n,), dtype=np.float32)
        self.obs_layout = obs_layout(n, self._obs_blocks)
        size = max(s.stop for s in self.obs_layout.values())
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (size,), dtype=np.float32)
        self._obs_starts = block_starts(self.obs_layout)
        self._obs_command = self.obs_layout["command"]
        self._obs_buffer = np.zeros(size)  # the state blocks summarize() writes
        self._summarized = None  # the state whose blocks the buffer holds
        if args.command_interval is not None:  # in control periods
            self._commands.every = max(int(round(args.command_interval / self._dt)), 1)
        self._renderer = None
        self._camera = None
        self._reset_state()
        self._prepare_layouts()

    def _prepare_layouts(self) -> None:
        """The controller's layouts of the gait's schedules, built now
        (:func:`~so3loco.controller.base.prepare_gait`). On a plane (or relief the planner
        does not see) every plan's limits are the plane's; a maneuver's schedule and
        per-foothold limits are left to the solves."""
        if self._run is None and not self._plan_terrain.relief:
            limits = plane_limits(self._robot, self._surface)
            prepare_gait(self._controller, self._gait, limits, self._surface.frame)

    def _reset_state(self) -> None:
        n = self._robot.n_legs
        self._t = 0.0
        self._clock = 0.0  # the contact schedule's time: self._t, or a maneuver's retimed clock
        self._feet = np.zeros((n, 3))
        self._contact = np.ones(n, dtype=bool)
        self._swing = SwingPlan(
            np.zeros((n, 3)),
            np.zeros((n, 3)),
            np.zeros(n),
            np.zeros(n),
            self._surface.normal,
            np.full(n, _SWING_APEX * self._robot.leg_length),
        )
        self._swing_stale = False  # the swing feet need aiming before they are shown
        self._command = Command(0.0, 0.0, 0.0, self._height)
        self._anchor = ReferenceAnchor(np.zeros(3), 0.0)
        self._pushes.reset()
        self._push = self._pushes.wrench
        self._last_solution = None
        self._last_forces = np.zeros((n, 3))
        self._state = None
        self._track = None  # (state, yaw, R_d, v_d, orientation error) of the last state seen
        self._steps = 0
        self._last_action = np.zeros(3 * n)

    # -- helpers --------------------------------------------------------------------------
    @property
    def robot(self):
        return self._robot

    @property
    def gait(self):
        return self._gait

    @property
    def surface(self):
        return self._surface

    @property
    def command(self) -> Command:
        return self._command

    @property
    def terrain(self):
        """The ground of this episode (:mod:`so3loco.controller.terrain`)."""
        return self._terrain

    @property
    def terrain_level(self) -> int:
        """The terrain's difficulty, 0 … 9; a new level takes effect at the next reset (a
        curriculum sets it between episodes)."""
        return self._terrain_level

    @terrain_level.setter
    def terrain_level(self, level: int) -> None:
        self._terrain_level = check_int("terrain_level", level, 0, TERRAIN_LEVELS - 1)

    def _set_terrain(self, terrain) -> None:
        """The world's terrain, and what the planner knows of it (all, or the flat plane)."""
        self._terrain = terrain
        self._fidelity.set_terrain(terrain)
        self._plan_terrain = terrain if self._terrain_aware else FlatTerrain(self._surface)
        self._terrain_uploaded = False  # a renderer shows the old relief until re-uploaded

    @property
    def fidelity(self):
        """The simulation (:class:`~so3loco.envs.srb_fidelity.SRBFidelity` or
        :class:`~so3loco.envs.articulated_fidelity.ArticulatedFidelity`) and its MuJoCo
        model and data."""
        return self._fidelity

    @property
    def commands(self) -> CommandSource:
        """Where this env's commands come from: fixed or sampled, its ranges and interval."""
        return self._commands

    @property
    def controller(self):
        """The controller (:class:`so3loco.controller.Controller`) that solves every step."""
        return self._controller

    @property
    def state(self) -> BodyState:
        return self._state

    def set_command(self, command) -> None:
        """Command ``(v_x, v_y, yaw_rate)`` from now on: the observation and the controller's
        next solve see it, the next step's reward is against it. ``ValueError``/``TypeError``
        naming what is wrong, and nothing changes, for a bad one (a standing gait takes only
        zeros; a maneuver none)."""
        command = check_vector("command", command, 3, "(vx, vy, yaw_rate)")
        if self._maneuver is not None:
            raise ValueError("a maneuver sets the motion: it takes no command")
        vx, vy, yaw = self._commands.check(command)
        if self._state is None:
            raise RuntimeError("call reset() before set_command()")
        self._switch_command(Command(vx, vy, yaw, self._height))
        if self._mode.solves or self._expert_labels:
            self._solve()  # the next step's forces and labels follow the new command

    def _switch_command(self, command: Command) -> None:
        self._command = command
        self._track = None  # the desired velocity of the current state changed

    def _sample_command(self) -> Command:
        return self._commands.sample(self.np_random, self._height)

    @property
    def _planner(self):
        """The planner's module (:data:`PLANNERS`; kept by name, so the env pickles)."""
        return PLANNERS[self._planner_name]

    def _advance_clock(self) -> None:
        """The schedule's time for the new state: the env's, or the maneuver's retimed by
        detected touch-down (:class:`~so3loco.envs.maneuver_run.ManeuverRun`)."""
        if self._run is None:
            self._clock = self._t
        else:
            self._run.advance(self._state)
            self._clock = self._run.clock

    def _advance_reference(self) -> None:
        """Move the reference to the new time: along the command, or the maneuver's clock."""
        if self._run is None:
            self._planner.advance_anchor(self._anchor, self._surface, self._command, self._dt)
        else:
            self._anchor.p = self._run.point()

    def plan_problem(self):
        """The MPC problem of the current state (what :meth:`_solve` hands the controller)."""
        return self._planner.plan(
            self._robot,
            self._gait,
            self._surface,
            self._clock,
            self._state,
            self._feet,
            self._anchor,
            self._command,
            self._config.horizon,
            self._dt,
            self._fidelity.max_step,
            self._foothold_hip,
            None if self._run is None else self._run.reference(self._config.horizon),
            self._plan_terrain,
            None if self._run is None else self._run.steps,
        )

    def _solve(self):
        self._last_solution = self._controller.solve(self._state, self.plan_problem())
        return self._last_solution

    def expert_action(self) -> np.ndarray:
        """The controller's first forces in the ``"grf"`` action space (swing legs 0)."""
        sol = self._last_solution if self._last_solution is not None else self._solve()
        a = self._limits.to_unit(sol.u0)
        a[~self._contact] = 0.0
        return a.reshape(-1).astype(np.float32)

    def forces_from_action(self, action: np.ndarray) -> np.ndarray:
        """World forces ``(n_legs, 3)`` the action asks for, projected onto (14), (15)."""
        base = None
        if self._mode.solves:
            sol = self._last_solution if self._last_solution is not None else self._solve()
            base = sol.u0
        return self._actuation.forces(action, self._limits, self._contact, base)

    def _actuate(self, forces: np.ndarray, action: np.ndarray, n_steps: int) -> bool:
        """Run the fidelity for ``n_steps`` physics steps (:class:`~so3loco.envs.actions.
        Actuation`); False on a blow-up."""
        return self._actuation.run(
            self._fidelity, forces, action, self._contact, self._swing, self._push, n_steps
        )

    # -- Gymnasium API --------------------------------------------------------------------
    def check_reset_options(self, options: dict[str, Any] | None):
        """``ValueError`` naming what is wrong unless ``reset(options=options)`` would take
        them; changes nothing. Returns the parsed :class:`~so3loco.envs.start.StartOptions`."""
        start_options = parse_start_options(options)
        if start_options.command is not None:
            self._commands.check(start_options.command)
        return start_options

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode; ``options`` sets parts of the start (:mod:`so3loco.envs.start`)."""
        start_options = self.check_reset_options(options)
        super().reset(seed=seed)
        self._reset_state()
        self._controller.reset()
        rng = self.np_random
        # the episode's ground, drawn first (a flat one draws nothing)
        name, level = self._terrain_name, self._terrain_level
        self._set_terrain(make_terrain(name, level, rng, self._surface))
        robot, surf = self._robot, self._surface
        self._command = self._sample_command()
        if start_options.command is not None:
            self._command = Command(*(float(c) for c in start_options.command), self._height)
        start = np.add(surf.origin, surf.start_offset) + self._height * surf.normal
        self._state = sample_start(rng, surf, start, start_options)
        feet = surf.project(self._state.p + robot.hip_array @ surf.frame.T)
        self._fidelity.randomize(rng, self._rand)
        self._fidelity.reset(self._state, feet)
        self._state = self._fidelity.read_state()
        self._set_feet(self._fidelity.feet())
        self._anchor = ReferenceAnchor(start, 0.0)
        self._origin = start
        if self._run is not None:
            self._run.reset(start)
        self._contact = self._gait.contact_at(self._clock)
        self._lift_off(~self._contact)
        if self._mode.solves or self._expert_labels:
            self._solve()
        _, errors, _ = self._summarize(self._last_forces)
        obs = self._observation()
        info = self._info_base(errors)
        if self._expert_labels:
            info["expert_action"] = self.expert_action()
            info["expert_mpc"] = self._last_solution.stats(self._report_timing)
        return obs, info

    def step(self, action):
        action = np.asarray(action, dtype=float)
        if action.shape != self.action_space.shape:
            raise ValueError(f"action has shape {action.shape}, expected {self.action_space.shape}")
        if not np.isfinite(action).all():
            raise ValueError(f"action must be finite, got {action.tolist()}")
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        forces = self.forces_from_action(action)
        solution = self._last_solution if self._mode.solves else None
        self._update_push()
        self._plan_swing()
        delay = min(self._rand.latency_steps, self._n_sub)
        ok = True
        if delay:  # the last period's command acts until the new one arrives
            held = np.where(self._contact[:, None], self._last_forces, 0.0)
            ok = self._actuate(held, self._last_action, delay)
        ok = ok and self._actuate(forces, action, self._n_sub - delay)
        self._last_forces = forces
        self._t += self._dt
        fall = None
        if ok:
            self._state = self._fidelity.read_state()
            self._advance_clock()
            self._advance_reference()
            if self._run is None:
                self._planner.follow_anchor(
                    self._anchor, self._surface, self._state.p, _MAX_ANCHOR_OFFSET
                )
            self._update_contacts()
            # the fall, reward and info of this step are against the command in force during it
            code, errors, raw = self._summarize(forces)
            fall = None if code < 0 else FALL_REASONS[code]
            terms = [w * r for w, r in zip(_TERM_WEIGHTS, raw.tolist(), strict=True)]
            info = self._info_base(errors)
        else:
            fall = "nonfinite"
            terms = [0.0] * len(TERMS)
            info = {"time": self._t}
        terminated = fall is not None
        reward = float(sum(terms))
        info.update(zip(_REWARD_KEYS, terms, strict=True))
        info["forces"] = forces
        if solution is not None:
            info["mpc"] = solution.stats(self._report_timing)
        self._last_action = action.copy()
        self._steps += 1
        if not terminated and self._commands.due(self._steps):
            self._switch_command(self._sample_command())
        self._last_solution = None
        if not terminated and (self._mode.solves or self._expert_labels):
            self._solve()
        obs = self._observation() if ok else np.zeros(self.observation_space.shape, np.float32)
        if terminated:
            info["fall_reason"] = fall
        elif self._expert_labels:
            info["expert_action"] = self.expert_action()
            info["expert_mpc"] = self._last_solution.stats(self._report_timing)
        return obs, reward, terminated, False, info

    # -- pieces of a step -----------------------------------------------------------------
    def _update_push(self) -> None:
        self._push = self._pushes.update(self._t, self.np_random, self._state.R)

    def _foothold(self, legs: np.ndarray, lead: np.ndarray) -> np.ndarray:
        """Footholds (13) of ``legs`` for touch-downs ``lead (len(legs),)`` seconds from now."""
        steps = rotations = None
        if self._run is not None:  # a turning maneuver's steps replace the rotations
            steps = self._run.steps(legs, lead)
            rotations = self._run.rotations(lead) if steps is None else None
        return self._planner.touchdown_footholds(
            self._robot,
            self._surface,
            self._state,
            self._anchor,
            self._command,
            self._gait.t_stance,
            legs,
            lead,
            self._foothold_hip,
            self._fidelity.max_step,
            rotations,
            self._plan_terrain,
            steps,
        )

    def _lift_off(self, legs: np.ndarray) -> None:
        """Start swings: from the current foot positions, landing at the next stance."""
        idx = np.nonzero(legs)[0]
        if idx.size == 0:
            return
        sw = self._swing
        sw.start[idx] = self._feet[idx]
        sw.t_lift[idx] = self._t
        sw.t_land[idx] = self._t + self._gait.time_to_touchdown(self._clock)[idx]
        self._plan_swing()

    @property
    def swing(self) -> SwingPlan:
        """The swing feet's paths, aimed at their footholds (13). A fidelity whose feet only
        show them (``follows_swing`` False: the SRB's massless feet) has them aimed when
        asked, from the state then, not every step."""
        if self._swing_stale:
            self._aim_swing()
        return self._swing

    def _plan_swing(self) -> None:
        """Re-aim the swinging feet now where the fidelity follows them, else when asked."""
        if self._fidelity.follows_swing:
            self._aim_swing()
        else:
            self._swing_stale = True

    def _aim_swing(self) -> None:
        """Re-aim every swinging foot at its foothold (13) from the current state."""
        self._swing_stale = False
        idx = np.nonzero(~self._contact)[0]
        if idx.size:
            sw = self._swing
            sw.target[idx] = self._foothold(idx, np.maximum(sw.t_land[idx] - self._t, 0.0))
            base = _SWING_APEX * self._robot.leg_length
            sw.apex[idx] = clearing_apex(self._plan_terrain, sw.start[idx], sw.target[idx], base)

    def _set_feet(self, feet: np.ndarray) -> None:
        """The feet, and the force limits of the actions at them: in the contact frame of the
        ground the planner sees under each foot, as its plan's first step has them."""
        self._feet = feet
        self._limits = self._plan_terrain.force_limits(self._robot, feet)

    def _update_contacts(self) -> None:
        new = self._gait.contact_at(self._clock)
        touchdown = np.nonzero(new & ~self._contact)[0]
        if touchdown.size:
            self._fidelity.touchdown(touchdown, self._foothold(touchdown, np.zeros(touchdown.size)))
        self._set_feet(self._fidelity.feet())
        lift = ~new & self._contact
        self._contact = new
        self._lift_off(lift)

    def _summarize(self, forces: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
        """The current state's fall index, errors and unweighted reward terms, with
        ``forces`` the step's; its observation blocks into the buffer
        (:func:`~so3loco.envs.step_summary.summarize`)."""
        s = self._state
        R_d, v_d, err = self._tracking()
        self._summarized = s
        return summarize(
            s.R, s.w, s.p, s.v, self._surface.frame, R_d, v_d, err, self._anchor.p,
            self._feet, self._contact, self._phase(),
            float(self._terrain.height(s.p)), float(self._surface.height(self._anchor.p)),
            self._height, self._robot.leg_length, forces, self._weight, self._obs_starts,
            self._obs_buffer,
        )  # fmt: skip

    def _phase(self) -> float:
        """The gait phase of the schedule's clock (rad), the observation's ``"phase"``."""
        return 2 * np.pi * ((self._clock / self._gait.period) % 1.0)

    def _tracking(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(R_d, v_d, Log(R_dᵀ R))`` of the current state, computed once per state."""
        cached = self._track
        key = (self._anchor.yaw, self._clock)
        if cached is None or cached[0] is not self._state or cached[1] != key:
            if self._run is None:
                R_d, v_d, err = self._planner.tracking(
                    self._surface, self._anchor.yaw, self._command, self._state.R
                )
            else:
                R_d, v_d = self._run.desired()
                err = so3.log(R_d.T @ self._state.R)
            cached = (self._state, key, R_d, v_d, err)
            self._track = cached
        return cached[2], cached[3], cached[4]

    def errors(self) -> dict[str, float]:
        """Tracking errors of the current state: velocity (m/s), orientation (rad), position (m)."""
        s = self._state
        _, v_d, err = self._tracking()
        e = rewards.tracking_errors(s.v, v_d, err, s.p, np.asarray(self._anchor.p, float))
        return {"velocity": float(e[0]), "orientation": float(e[1]), "position": float(e[2])}

    def _observation(self) -> np.ndarray:
        """The observation of the current state: the state blocks :meth:`_summarize` wrote,
        the command in force now, the optional blocks, noise and the clip."""
        if self._summarized is not self._state:  # blocks of another state: write them
            self._summarize(self._last_forces)
        obs = self._obs_buffer.copy()
        c = self._command
        obs[self._obs_command] = (c.vx, c.vy, c.yaw_rate)
        for name, value in self._optional_blocks().items():
            obs[self.obs_layout[name]] = value
        return finish_observation(obs, self._rand.obs_noise, self.np_random)

    def _optional_blocks(self) -> dict[str, np.ndarray]:
        """The values of the optional observation blocks asked for (``obs_blocks``)."""
        s, values = self._state, {}
        if "joints" in self._obs_blocks:
            values["joints"] = np.concatenate(self._fidelity.joint_state())
        if "last_action" in self._obs_blocks:
            values["last_action"] = self._last_action
        if "height_scan" in self._obs_blocks:
            values["height_scan"] = height_scan(self._terrain, s.R, s.p)
        return values

    def _info_base(self, errors: np.ndarray) -> dict[str, Any]:
        """The info every step has; ``errors`` from :meth:`_summarize`."""
        velocity, orientation, position = errors.tolist()
        info = {
            "time": self._t,
            "contact": self._contact.copy(),
            "command": np.array([self._command.vx, self._command.vy, self._command.yaw_rate]),
            "push_force": self._push[:3].copy(),
            "push_torque": self._push[3:].copy(),
            "errors": {"velocity": velocity, "orientation": orientation, "position": position},
            "reach_violations": self._fidelity.reach_violations(self._state, self._contact),
        }
        if self._privileged:
            info["privileged"] = {
                **self._fidelity.sampled,
                "push_force": self._push[:3].copy(),
                "push_torque": self._push[3:].copy(),
                "contact_forces": self._last_forces.copy(),
                "height_scan": height_scan(self._terrain, self._state.R, self._state.p),
            }
        return info

    # -- copies ---------------------------------------------------------------------------
    def __getstate__(self) -> dict:
        """Pickle and deepcopy without the renderer (GL handles): a copy makes its own."""
        state = self.__dict__.copy()
        state["_renderer"] = None
        state["_camera"] = None
        return state

    # -- rendering ------------------------------------------------------------------------
    def render(self):
        if self.render_mode != "rgb_array":
            return None
        import mujoco

        model, data = self._fidelity.model, self._fidelity.data
        if self._renderer is None:
            width, height = self._frame
            self._renderer = mujoco.Renderer(model, height, width)
            cam = mujoco.MjvCamera()
            if self._camera_mode == "follow":  # keeps the trunk in view as it moves
                cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
                cam.trackbodyid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
            else:  # looks at where the episode started
                cam.type = mujoco.mjtCamera.mjCAMERA_FREE
                cam.lookat[:] = self._origin
            cam.distance = 2.5 if self._camera_mode == "follow" else 4.0
            cam.elevation = -20.0
            # from the side and behind on the ground; facing the surface on a wall; from the
            # side, in front of them, where the terrain has faces (a wall ahead at +x)
            cam.azimuth = 120.0 if abs(self._surface.normal[2]) > 0.5 else 30.0
            if len(self._terrain.planes):
                cam.azimuth, cam.elevation, cam.distance = 80.0, -10.0, 3.0
            self._camera = cam
        if not self._terrain_uploaded:  # the GPU copy of the relief drawn at reset
            hfield = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_HFIELD, "terrain")
            if hfield >= 0:
                mujoco.mjr_uploadHField(model, self._renderer._mjr_context, hfield)
            self._terrain_uploaded = True
        self._fidelity.sync_scene(self._contact, self.swing)
        self._renderer.update_scene(data, camera=self._camera)
        return self._renderer.render().copy()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


# the manual (this module's docstring) is the class's, where help(env.unwrapped) shows it
LeggedEnv.__doc__ = __doc__.replace("{arguments}", env_config.arguments_table())
LeggedEnv.__init__.__signature__ = env_config.signature()
