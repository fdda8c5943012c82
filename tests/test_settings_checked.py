"""Every settings field and every problem input is checked before compiled code reads it:
numba does no bounds check, so a weight vector of the wrong length was read past its end and
the solve still said "converged"."""

import math

import numpy as np
import pytest

from so3loco.controller import BodyState, Command, PlanSpec, ReferenceAnchor, get_robot, plan
from so3loco.controller.mpc.base import FIELD_RANGES
from so3loco.controller.mpc.convex_mpc import ConvexMPC, ConvexMPCConfig
from so3loco.controller.mpc.nmpc import NMPC, NMPCConfig
from so3loco.controller.planner.gaits import get_gait
from so3loco.controller.surface import GROUND

CONFIGS = [NMPCConfig, ConvexMPCConfig]


def _wrong_values(name):
    """(value, error type) pairs that are wrong for the field ``name`` in each way."""
    kind, low, high, open_ = FIELD_RANGES[name]
    if kind == "int":
        return [
            (True, TypeError),
            (2.0, TypeError),
            ("3", TypeError),
            (low - 1, ValueError),
            (high + 1, ValueError),
        ]
    if kind == "float":
        out = [
            (math.nan, ValueError),
            (math.inf, ValueError),
            (-math.inf, ValueError),
            ("0.1", TypeError),
            (True, TypeError),
            (high + 1.0, ValueError),
        ]
        out.append((low if open_ else low - 1.0, ValueError))
        return out
    return [
        ((1.0,), ValueError),
        ((1.0, 1.0), ValueError),
        ((1.0,) * 7, ValueError),
        ((1.0, math.nan, 1.0), ValueError),
        ((1.0, math.inf, 1.0), ValueError),
        ((-1.0, 1.0, 1.0), ValueError),
        (1.0, TypeError),
        ("abc", TypeError),
        ((1.0, "x", 1.0), TypeError),
    ] + [((0.0, 0.0, 0.0), ValueError)] * open_


@pytest.mark.parametrize("config", CONFIGS, ids=lambda c: c.__name__)
def test_every_settings_field_wrong_in_every_way_is_refused_naming_it(config):
    from dataclasses import fields

    checked = [f.name for f in fields(config) if f.name in FIELD_RANGES]
    assert {"horizon", "dt", "q_phi", "q_w", "q_p", "q_v", "r_force"} <= set(checked)
    for name in checked:
        for value, error in _wrong_values(name):
            with pytest.raises(error, match=name):
                config(**{name: value})


def test_the_settings_in_range_are_taken_and_normalised():
    cfg = NMPCConfig(q_p=[1, 2, 3], horizon=np.int64(10), dt=0.02)
    assert cfg.q_p == (1.0, 2.0, 3.0) and type(cfg.horizon) is int
    assert cfg.q_diag.shape == (12,)
    assert NMPCConfig(q_w=(0.0, 0.0, 0.0)).q_w == (0.0, 0.0, 0.0)  # a zero weight is a weight


def _problem(robot, R_d=None, mu=None):
    import dataclasses

    gait = get_gait(robot.name, "trot")
    S = GROUND.frame
    p = np.array([0.0, 0.0, robot.nominal_height])
    state = BodyState(np.eye(3), np.zeros(3), p, np.zeros(3))
    feet = GROUND.project(p + robot.hip_array)
    prob = plan(
        PlanSpec(robot, gait, GROUND, 12, 0.025),
        0.0,
        state,
        feet,
        ReferenceAnchor(p, 0.0),
        Command(0.5, 0.0, 0.0, robot.nominal_height),
    )
    if R_d is not None:
        R = prob.reference.R.copy()
        R[3] = R_d
        prob = dataclasses.replace(prob, reference=dataclasses.replace(prob.reference, R=R))
    if mu is not None:
        prob = dataclasses.replace(prob, limits=dataclasses.replace(prob.limits, mu=mu))
    assert S.shape == (3, 3)
    return state, prob


@pytest.mark.parametrize("controller", [NMPC, ConvexMPC], ids=["nmpc", "convex_mpc"])
@pytest.mark.parametrize(
    "wrong, match",
    [
        (dict(R_d=np.diag([1.0, 1.0, 2.0])), r"reference R\[3\] is not a rotation"),
        (dict(R_d=np.diag([1.0, 1.0, -1.0])), r"reference R\[3\] is not a rotation"),
        (dict(mu=math.nan), "mu must be finite"),
        (dict(mu=-0.5), "mu must be finite and >= 0"),
    ],
)
def test_a_problem_that_is_not_one_is_refused_not_converged(controller, wrong, match):
    robot = get_robot("quadruped")
    solver = controller(robot)
    state, good = _problem(robot)
    assert solver.solve(state, good).u0.shape == (4, 3)
    state, bad = _problem(robot, **wrong)
    with pytest.raises(ValueError, match=match):
        solver.solve(state, bad)
