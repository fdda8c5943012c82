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
(:mod:`so3loco.envs.task.start`), e.g. ``env.reset(seed=0, options={"orientation": (0.6, 0, 0)})``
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

import sys
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from so3loco.controller import (
    BodyState,
    Command,
    make_controller,
)
from so3loco.controller.planner.swing import SwingPlan
from so3loco.controller.terrain import FlatTerrain

from . import env_config, rewards
from .actions import ACTION_MODES, Actuation
from .arguments import (
    check_int,
    check_vector,
)
from .env_config import FIDELITIES, RENDER_MODES, EnvConfig
from .loop.control_loop import ControlLoop
from .loop.maneuver_run import ManeuverRun
from .observation import OBS_BOUND, block_starts, finish_observation, height_scan, obs_layout
from .registry import COMMAND_RANGES as DEFAULT_RANGES
from .rendering import FrameRenderer
from .step_summary import TERMS, summarize
from .task.commands import CommandSource
from .task.start import parse_start_options, sample_start
from .task.terrains import TERRAIN_LEVELS, make_terrain
from .termination import FALL_REASONS

__all__ = ["LeggedEnv", "ACTION_MODES", "FIDELITIES", "DEFAULT_RANGES"]

_TERM_WEIGHTS = tuple(rewards.WEIGHTS[name] for name in TERMS)
_REWARD_KEYS = tuple(f"reward_{name}" for name in TERMS)
_MAX_TOUCHDOWN_WAIT = 0.1  # s a maneuver's schedule waits past its planned touch-down


class LeggedEnv(gym.Env):
    """A legged robot with the NMPC on SO(3) inside; the manual is set below as ``__doc__``."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 40}

    def __init__(self, **kwargs):
        # every argument is declared once, and checked before anything is built
        config = self.config = EnvConfig.from_kwargs(kwargs)
        """The env's arguments, checked (:class:`~so3loco.envs.env_config.EnvConfig`)."""
        self._robot, self._surface = config.robot_spec, config.surface_spec
        self._maneuver, self._gait = config.maneuver, config.schedule
        self._action_mode = config.action_mode
        self._mode = ACTION_MODES[config.action_mode]
        self._expert_labels = config.expert_labels
        self._report_timing = config.report_timing
        self._obs_blocks, self._privileged = config.obs_blocks, config.privileged_info
        self._commands, self._pushes = config.commands(), config.pushes()
        self._rand = config.randomization()
        self._actuation = Actuation(
            self._mode,
            self._robot.f_max,
            self._surface.frame,
            config.residual_scale,
            *config.joint_gains,
        )
        self.render_mode = config.render_mode
        self._view = FrameRenderer(config.frame, config.camera)
        self._controller = make_controller(
            config.controller, self._robot, config.controller_config, self._surface, self._gait
        )
        self._config = self._controller.config
        self._dt = self._config.dt
        self._run = (
            None
            if self._maneuver is None
            else ManeuverRun(self._maneuver, self._surface, self._dt, _MAX_TOUCHDOWN_WAIT)
        )
        physics_dt = config.physics_dt
        self._n_sub = int(round(self._dt / physics_dt))
        if self._n_sub < 1 or abs(self._n_sub * physics_dt - self._dt) > 1e-9:
            raise ValueError(
                f"physics_dt must split the control period {self._dt} s into whole physics "
                f"steps (e.g. 1e-3, 5e-4), got {physics_dt!r}"
            )
        self._terrain_name = config.terrain
        self._terrain_level = config.terrain_level
        self._terrain_aware = config.terrain_aware
        # the model is built with a relief of the kind; each reset draws the episode's
        world = make_terrain(
            config.terrain, config.terrain_level, np.random.default_rng(0), self._surface
        )
        self._fidelity = FIDELITIES[config.fidelity](
            self._robot, self._surface, physics_dt, terrain=world, model_file=config.model_file
        )
        self._height = self._fidelity.nominal_height
        uses_joints = self._mode.joints or "joints" in self._obs_blocks
        if uses_joints and self._fidelity.n_joints != 3 * self._robot.n_legs:
            raise ValueError(
                f"the joint modes and the 'joints' block take three joints per leg; the model "
                f"of {self._robot.name!r} has {self._fidelity.n_joints} joints on "
                f"{self._robot.n_legs} legs (the force modes drive any number)"
            )
        self.loop = ControlLoop(
            self._robot,
            self._surface,
            self._gait,
            self._run,
            self._controller,
            self._fidelity,
            config.foothold_hip,
            self._height,
            FlatTerrain(self._surface),
        )
        """The control loop (:class:`~so3loco.envs.loop.control_loop.ControlLoop`)."""
        self._set_terrain(world)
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
        if config.command_interval is not None:  # in control periods
            self._commands.every = max(int(round(config.command_interval / self._dt)), 1)
        self.loop.prepare()
        if self.loop.warm_up() > 2.0:  # new sources compiled the kernels: say it once
            print(
                "so3loco: compiled the controller's kernels (numba caches them, once per "
                "version of the sources)",
                file=sys.stderr,
            )
        self._reset_state()

    def _reset_state(self) -> None:
        n = self._robot.n_legs
        self.loop.clear()
        self._pushes.reset()
        self._push = self._pushes.wrench
        self._last_forces = np.zeros((n, 3))
        self._steps = 0
        self._last_action = np.zeros(3 * n)

    # -- helpers --------------------------------------------------------------------------
    @property
    def robot(self):
        return self._robot

    @property
    def command_ranges(self) -> tuple[tuple[float, float], ...]:
        """The ranges commands are drawn from and must lie in: ``((vx_min, vx_max),
        (vy_min, vy_max), (yaw_min, yaw_max))``."""
        return self._commands.ranges

    @property
    def action_mode(self) -> str:
        """What an action is (:data:`~so3loco.envs.actions.ACTION_MODES`)."""
        return self._action_mode

    @property
    def gait(self):
        return self._gait

    @property
    def surface(self):
        return self._surface

    @property
    def command(self) -> Command:
        """The command in force (the control loop's)."""
        return self.loop.command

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
        self.loop.plan_terrain = terrain if self._terrain_aware else FlatTerrain(self._surface)
        self.loop.terrain = terrain
        self._view.terrain_changed()  # a renderer shows the old relief until re-uploaded

    @property
    def fidelity(self):
        """The simulation (:class:`~so3loco.envs.fidelity.srb_fidelity.SRBFidelity` or
        :class:`~so3loco.envs.fidelity.articulated_fidelity.ArticulatedFidelity`) and its MuJoCo
        model and data."""
        return self._fidelity

    @property
    def physics_steps(self) -> int:
        """Physics steps per env step (``control period / physics_dt``)."""
        return self._n_sub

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
        """The measured state of the body (the control loop's)."""
        return self.loop.state

    def set_command(self, command) -> None:
        """Command ``(v_x, v_y, yaw_rate)`` from now on: the observation and the controller's
        next solve see it, the next step's reward is against it. ``ValueError``/``TypeError``
        naming what is wrong, and nothing changes, for a bad one (a standing gait takes only
        zeros; a maneuver none)."""
        command = check_vector("command", command, 3, "(vx, vy, yaw_rate)")
        if self._maneuver is not None:
            raise ValueError("a maneuver sets the motion: it takes no command")
        vx, vy, yaw = self._commands.check(command)
        if self.loop.state is None:
            raise RuntimeError("call reset() before set_command()")
        self.loop.switch_command(Command(vx, vy, yaw, self._height))
        if self._mode.solves or self._expert_labels:
            self.loop.solve()  # the next step's forces and labels follow the new command

    def _sample_command(self) -> Command:
        return self._commands.sample(self.np_random, self._height)

    def plan_problem(self):
        """The MPC problem of the current state (:meth:`ControlLoop.plan_problem
        <so3loco.envs.loop.control_loop.ControlLoop.plan_problem>`)."""
        return self.loop.plan_problem()

    def expert_action(self) -> np.ndarray:
        """The controller's first forces in the ``"grf"`` action space (swing legs 0)."""
        return self.loop.expert_action()

    def forces_from_action(self, action: np.ndarray) -> np.ndarray:
        """World forces ``(n_legs, 3)`` the action asks for, projected onto (14), (15)."""
        loop = self.loop
        base = loop.expert_forces() if self._mode.solves else None
        return self._actuation.forces(action, loop.limits, loop.contact, base)

    def _actuate(self, forces: np.ndarray, action: np.ndarray, n_steps: int) -> bool:
        """Run the fidelity for ``n_steps`` physics steps (:class:`~so3loco.envs.actions.
        Actuation`); False on a blow-up."""
        loop = self.loop
        return self._actuation.run(
            self._fidelity, forces, action, loop.contact, loop.followed_swing(), self._push, n_steps
        )

    # -- Gymnasium API --------------------------------------------------------------------
    def check_reset_options(self, options: dict[str, Any] | None):
        """``ValueError`` naming what is wrong unless ``reset(options=options)`` would take
        them; changes nothing. Returns the parsed :class:`~so3loco.envs.task.start.StartOptions`."""
        start_options = parse_start_options(options)
        if start_options.command is not None:
            if self._maneuver is not None:
                raise ValueError("a maneuver sets the motion: reset option 'command' is refused")
            self._commands.check(start_options.command)
        return start_options

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode; ``options`` sets parts of the start
        (:mod:`so3loco.envs.task.start`)."""
        start_options = self.check_reset_options(options)
        super().reset(seed=seed)
        self._reset_state()
        self._controller.reset()
        rng = self.np_random
        # the episode's ground, drawn first (a flat one draws nothing)
        name, level = self._terrain_name, self._terrain_level
        self._set_terrain(make_terrain(name, level, rng, self._surface))
        robot, surf = self._robot, self._surface
        command = self._sample_command()
        if start_options.command is not None:
            command = Command(*(float(c) for c in start_options.command), self._height)
        start = np.add(surf.origin, surf.start_offset) + self._height * surf.normal
        state = sample_start(rng, surf, start, start_options)
        feet = surf.project(state.p + robot.hip_array @ surf.frame.T)
        self._fidelity.randomize(rng, self._rand)
        self._fidelity.reset(state, feet)
        self.loop.start(self._fidelity.read_state(), command, start)
        if self._mode.solves or self._expert_labels:
            self.loop.solve()
        _, errors, _ = self._summarize(self._last_forces)
        obs = self._observation()
        info = self._info_base(errors)
        if self._expert_labels:
            info["expert_action"] = self.expert_action()
            info["expert_mpc"] = self.loop.solution.stats(self._report_timing)
        return obs, info

    def step(self, action):
        raw = np.asarray(action)
        if raw.dtype.kind not in "fiu":  # strings, complex, bools, objects: not an action
            raise ValueError(
                f"action must be an array of real numbers, got dtype {raw.dtype} "
                f"({type(action).__name__})"
            )
        action = raw.astype(float, copy=False)
        if action.shape != self.action_space.shape:
            raise ValueError(f"action has shape {action.shape}, expected {self.action_space.shape}")
        if not np.isfinite(action).all():
            raise ValueError(f"action must be finite, got {action.tolist()}")
        loop = self.loop
        if loop.state is None:
            raise RuntimeError("call reset() before step()")
        forces = self.forces_from_action(action)
        solution = loop.solution if self._mode.solves else None
        self._update_push()
        loop.plan_swing()
        delay = min(self._rand.latency_steps, self._n_sub)
        ok = True
        if delay:  # the last period's command acts until the new one arrives
            held = np.where(loop.contact[:, None], self._last_forces, 0.0)
            ok = self._actuate(held, self._last_action, delay)
        ok = ok and self._actuate(forces, action, self._n_sub - delay)
        self._last_forces = forces
        loop.t += self._dt
        fall = None
        if ok:
            loop.advance(self._fidelity.read_state(whole_body=loop.pushing_off()))
            # the fall, reward and info of this step are against the command in force during it
            code, errors, raw = self._summarize(forces)
            fall = None if code < 0 else FALL_REASONS[code]
            terms = [w * r for w, r in zip(_TERM_WEIGHTS, raw.tolist(), strict=True)]
            info = self._info_base(errors)
        else:
            fall = "nonfinite"
            terms = [0.0] * len(TERMS)
            info = {"time": loop.t}
        terminated = fall is not None
        reward = float(sum(terms))
        info.update(zip(_REWARD_KEYS, terms, strict=True))
        info["forces"] = forces
        if solution is not None:
            info["mpc"] = solution.stats(self._report_timing)
        self._last_action = action.copy()
        self._steps += 1
        if not terminated and self._commands.due(self._steps):
            loop.switch_command(self._sample_command())
        loop.solution = None
        if not terminated and (self._mode.solves or self._expert_labels):
            loop.solve()
        obs = self._observation() if ok else np.zeros(self.observation_space.shape, np.float32)
        if terminated:
            info["fall_reason"] = fall
        elif self._expert_labels:
            info["expert_action"] = self.expert_action()
            info["expert_mpc"] = loop.solution.stats(self._report_timing)
        return obs, reward, terminated, False, info

    # -- pieces of a step -----------------------------------------------------------------
    def _update_push(self) -> None:
        self._push = self._pushes.update(self.loop.t, self.np_random, self.loop.state.R)

    @property
    def swing(self) -> SwingPlan:
        """The swing feet's paths (:attr:`ControlLoop.swing
        <so3loco.envs.loop.control_loop.ControlLoop.swing>`)."""
        return self.loop.swing

    def _summarize(self, forces: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
        """The current state's fall index, errors and unweighted reward terms, with
        ``forces`` the step's; its observation blocks into the buffer
        (:func:`~so3loco.envs.step_summary.summarize`)."""
        loop = self.loop
        s = loop.state
        R_d, v_d, err = loop.tracking()
        self._summarized = s
        return summarize(
            s.R,
            s.w,
            s.p,
            s.v,
            self._surface.frame,
            R_d,
            v_d,
            err,
            loop.desired_point(),
            loop.feet,
            loop.contact,
            loop.phase(),
            float(self._terrain.height(s.p)),
            float(self._surface.height(loop.anchor.p)),
            self._height,
            self._robot.leg_length,
            forces,
            self._weight,
            self._obs_starts,
            self._obs_buffer,
        )

    def errors(self) -> dict[str, float]:
        """Tracking errors of the current state: velocity (m/s), orientation (rad), position
        (m)."""
        return self.loop.errors()

    def _observation(self) -> np.ndarray:
        """The observation of the current state: the state blocks :meth:`_summarize` wrote,
        the command in force now, the optional blocks, noise and the clip."""
        if self._summarized is not self.loop.state:  # blocks of another state: write them
            self._summarize(self._last_forces)
        obs = self._obs_buffer.copy()
        c = self.loop.command
        obs[self._obs_command] = (c.vx, c.vy, c.yaw_rate)
        for name, value in self._optional_blocks().items():
            obs[self.obs_layout[name]] = value
        return finish_observation(obs, self._rand.obs_noise, self.np_random)

    def _optional_blocks(self) -> dict[str, np.ndarray]:
        """The values of the optional observation blocks asked for (``obs_blocks``)."""
        s, values = self.loop.state, {}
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
        loop = self.loop
        c = loop.command
        info = {
            "time": loop.t,
            "contact": loop.contact.copy(),
            "command": np.array([c.vx, c.vy, c.yaw_rate]),
            "push_force": self._push[:3].copy(),
            "push_torque": self._push[3:].copy(),
            "errors": {"velocity": velocity, "orientation": orientation, "position": position},
            "reach_violations": self._fidelity.reach_violations(loop.state, loop.contact),
        }
        if self._privileged:
            info["privileged"] = {
                **self._fidelity.sampled,
                "push_force": self._push[:3].copy(),
                "push_torque": self._push[3:].copy(),
                "contact_forces": self._last_forces.copy(),
                "height_scan": height_scan(self._terrain, loop.state.R, loop.state.p),
            }
        return info

    # -- rendering ------------------------------------------------------------------------
    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self.loop.state is None:
            from gymnasium.error import ResetNeeded

            raise ResetNeeded("call reset() before render(): there is no state to draw yet")
        return self._view.frame(self._fidelity, self.loop, self.swing, self._surface, self._terrain)

    def close(self):
        self._view.close()


# the manual (this module's docstring) is the class's, where help(env.unwrapped) shows it
LeggedEnv.__doc__ = __doc__.replace("{arguments}", env_config.arguments_table())
LeggedEnv.__init__.__signature__ = env_config.signature()
