"""Bad or extreme input: clear errors at the door, never an exception from finite input."""

import dataclasses
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from test_nmpc import _problem

import so3loco.envs  # noqa: F401
from so3loco.controller import CONTROLLERS, BodyState, MPCProblem, make_controller, so3

NAMES = sorted(CONTROLLERS)


@pytest.mark.parametrize("name", NAMES)
def test_a_state_that_is_not_a_rotation_is_refused(name):
    robot, state, prob = _problem()
    ctrl = make_controller(name, robot)
    for R in (2.0 * np.eye(3), np.diag([1.0, 1.0, -1.0]), np.eye(3) + 1e-3):
        with pytest.raises(ValueError, match="state R is not a rotation"):
            ctrl.solve(BodyState(R, state.w, state.p, state.v), prob)
    with pytest.raises(ValueError, match="state w has shape"):
        ctrl.solve(BodyState(state.R, np.zeros(2), state.p, state.v), prob)


@pytest.mark.parametrize("name", NAMES)
def test_huge_finite_rates_fall_back_instead_of_raising(name):
    robot, state, prob = _problem()
    ctrl = make_controller(name, robot)
    for w in (1e4, 1e8, 1e300):
        sol = ctrl.solve(BodyState(state.R, np.array([w, 0.0, 0.0]), state.p, state.v), prob)
        assert np.all(np.isfinite(sol.forces)) and np.all(np.isfinite(sol.u0))
        if w == 1e300:  # every controller gives up on this one and says so
            assert sol.fallback and sol.status != "converged"
    if name.startswith("nmpc"):  # an overflowed rollout: the warm start, and the reason told
        assert sol.status == (
            "nonfinite_fallback (qp_failed (daqp exitflag 1, non-finite solution))"
        )


def test_a_contact_schedule_of_0_1_integers_means_what_it_says():
    robot, state, prob = _problem()
    as_int = dataclasses.replace(prob, contact=prob.contact.astype(int))
    assert as_int.contact.dtype == bool
    np.testing.assert_array_equal(as_int.contact, prob.contact)
    for name in NAMES:
        a = make_controller(name, robot).solve(state, prob)
        b = make_controller(name, robot).solve(state, as_int)
        np.testing.assert_array_equal(a.forces, b.forces)
    with pytest.raises(ValueError, match="stance flags"):
        dataclasses.replace(prob, contact=2 * prob.contact.astype(int))


def test_problem_fields_of_the_wrong_shape_are_named():
    _, _, prob = _problem()
    with pytest.raises(ValueError, match="problem lever has shape"):
        dataclasses.replace(prob, lever=prob.lever[:, :2])
    with pytest.raises(ValueError, match="reference R has shape"):
        ref = dataclasses.replace(prob.reference, R=prob.reference.R[:-1])
        MPCProblem(prob.contact, prob.lever, prob.footholds, ref, prob.limits)


def test_a_huge_residual_scale_keeps_info_finite():
    env = gym.make("so3loco/QuadrupedSRB-v0", action_mode="residual", residual_scale=1e307)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.ones(12))
    assert np.all(np.isfinite(info["forces"])) and np.isfinite(reward)
    limits = env.unwrapped.loop.limits
    local = info["forces"] @ limits.frame
    assert np.all(local[:, 2] <= limits.fn_max + 1e-9)


def test_rotation_of_a_planner_problem_is_still_a_rotation():
    """The tolerance does not refuse what the planner and MuJoCo produce."""
    robot, state, prob = _problem()
    R = so3.exp(np.array([0.3, -1.2, 2.9]))
    make_controller("nmpc", robot).solve(BodyState(R, state.w, state.p, state.v), prob)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["train", "residual", "QuadrupedSRB-v0", "--n-envs", "0"], "--n-envs"),
        (["train", "dagger", "QuadrupedSRB-v0", "--rounds", "0"], "--rounds"),
        (["rollout", "QuadrupedSRB-v0", "--seconds", "-1"], "--seconds"),
        (["train", "bc", "QuadrupedSRB-v0", "--dataset", "no/such-v0"], "no Minari dataset"),
        (["rollout", "QuadrupedSRB-v0", "--seed", "-1"], "argument --seed: expected an integer"),
        (["rollout", "QuadrupedSRB-v0", "--seconds", "0.001"], "one control period"),
        (["train", "bc", "QuadrupedSRB-v0", "--net-arch", "0"], "argument --net-arch"),
        (["train", "bc", "QuadrupedSRB-v0", "--net-arch", "64,abc"], "argument --net-arch"),
        (["rollout", "QuadrupedSRB-v0", "--dataset", "so3loco/noversion"], "argument --dataset"),
        (["rollout", "QuadrupedSRB-v0", "--dataset", "/abs/path-v0"], "argument --dataset"),
        (["rollout", "QuadrupedSRB-v0", "--dataset", "../escape-v0"], "argument --dataset"),
        (["eval", "runs/x", "QuadrupedSRB-v0", "--json", "."], "is a folder"),
        (
            ["rollout", "QuadrupedSRB-v0", "--seconds", "0.1", "--out", "/proc/so3loco/x"],
            "cannot use '/proc/so3loco'",
        ),
        (
            ["train", "bc", "QuadrupedSRB-v0", "--tiny", "--out", "/proc/so3loco/bc"],
            "cannot use '/proc/so3loco'",
        ),
    ],
)
def test_cli_mistakes_are_one_line_errors(argv, message):
    out = subprocess.run(
        [sys.executable, "-m", "so3loco.train.cli", *argv], capture_output=True, text=True
    )
    assert out.returncode == 2
    assert message in out.stderr and "Traceback" not in out.stderr


def test_integer_and_number_bounds_are_inclusive_or_exclusive_as_said():
    from so3loco.envs.arguments import check_int, check_number

    assert check_int("latency_steps", 25, 0, 25) == 25
    with pytest.raises(ValueError, match=r"latency_steps must be an integer in \[0, 25\]"):
        check_int("latency_steps", 26, 0, 25)
    with pytest.raises(ValueError, match=r"physics_dt must be > 0.0, got 0.0"):
        check_number("physics_dt", 0.0, minimum=0.0, exclusive_minimum=True)
    assert check_number("obs_noise", 0.0, minimum=0.0) == 0.0
    with pytest.raises(ValueError, match=r"obs_noise must be >= 0.0"):
        check_number("obs_noise", -1e-9, minimum=0.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(command=(9.0, 0.0, 0.0)), r"vx = 9 m/s is outside the quadruped's range \[0, 1.5\]"),
        (dict(command=(0.5, 0.0, 0.8)), r"yaw_rate = 0.8 rad/s .* widen it with yaw_rate_range"),
        (dict(command=(-0.5, 0.0, 0.0)), "widen it with vx_range"),
        (dict(vx_range=(0.0, 1e300)), r"vx_range=\(0.0, 1e\+300\) reaches beyond .* at most"),
        (dict(yaw_rate_range=(-50.0, 50.0)), "yaw_rate_range.* at most"),
        (dict(vx_range=(0.0, 2.0), command=(2.5, 0.0, 0.0)), "outside the given range"),
    ],
)
def test_commands_outside_the_ranges_in_force_are_refused_naming_how_to_widen(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make("so3loco/QuadrupedSRB-v0", action_mode="residual", **kwargs)


def test_a_widened_range_takes_the_command_and_set_command_keeps_to_it():
    env = gym.make(
        "so3loco/QuadrupedSRB-v0",
        action_mode="residual",
        command=(-0.3, 0, 0),
        vx_range=(-0.5, 1.5),
    )
    env.reset(seed=0)
    env.unwrapped.set_command((1.5, 0.0, 0.0))
    with pytest.raises(ValueError, match="outside the given range"):
        env.unwrapped.set_command((1.6, 0.0, 0.0))
    assert env.unwrapped.command.vx == 1.5  # unchanged by the refused one
    with pytest.raises(ValueError, match="outside"):
        env.reset(options={"command": (0.0, 0.0, 0.9)})


def test_the_cli_refuses_a_speed_outside_the_range_in_one_line(capsys, tmp_path):
    from so3loco.train import cli

    code = cli.main(["rollout", "QuadrupedSRB-v0", "--speed", "5", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert code == 2 and "--vx-range MIN,MAX" in err and "Traceback" not in err


@pytest.mark.parametrize(
    "override, use",
    [
        (dict(robot="biped"), "so3loco/BipedSRB-v0"),
        (dict(fidelity="articulated"), "so3loco/Quadruped-v0"),
        (dict(surface="wall"), "so3loco/QuadrupedWallSRB-v0"),
    ],
)
def test_an_ids_own_robot_fidelity_or_surface_is_not_overridden(override, use):
    with pytest.raises(ValueError, match=f"would build another env under its name: use '{use}'"):
        gym.make("so3loco/QuadrupedSRB-v0", **override)
    gym.make("so3loco/QuadrupedSRB-v0", robot="quadruped")  # its own value is no override
    with pytest.raises(ValueError, match="LeggedEnv"):  # no id has it
        gym.make("so3loco/QuadrupedBackflipSRB-v0", maneuver="floor_to_wall")


@pytest.mark.parametrize(
    "action",
    [
        np.array(["0.1"] * 12),
        np.zeros(12, dtype=complex),
        np.zeros(12, dtype=bool),
        np.array([None] * 12, dtype=object),
    ],
)
def test_actions_that_are_not_real_numbers_are_refused_and_change_nothing(action):
    env = gym.make("so3loco/QuadrupedSRB-v0", command=(1.0, 0.0, 0.0)).unwrapped
    env.reset(seed=0)
    before = env.loop.state.p.copy()
    with pytest.raises(ValueError, match="real numbers"):
        env.step(action)
    np.testing.assert_array_equal(env.loop.state.p, before)
    env.step(np.zeros(12))  # still usable
