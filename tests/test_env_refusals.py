"""Env arguments that were taken and then ignored, or that ended every episode "nonfinite",
are refused with the argument's name and what is valid."""

import gymnasium as gym
import pytest

import so3loco.envs  # noqa: F401


@pytest.mark.parametrize(
    "env_id, kwargs, match",
    [
        ("QuadrupedSRB-v0", dict(maneuver="backflip"), "maneuver='backflip' would build another"),
        ("Quadruped-v0", dict(maneuver="backflip"), "maneuver='backflip' would build another"),
        ("QuadrupedSRB-v0", dict(gait=""), "gait '' names no gait"),
        ("QuadrupedSRB-v0", dict(joint_kp=10.0), r"\['joint_kp'\] set the joint PD"),
        ("QuadrupedSRB-v0", dict(joint_kd=0.1), r"\['joint_kd'\] set the joint PD"),
        ("QuadrupedSRB-v0", dict(joint_scale=0.2), r"\['joint_scale'\] set the joint PD"),
        ("QuadrupedSRB-v0", dict(push_force=(1e300, 1e300)), "push_force must have max <="),
        ("QuadrupedSRB-v0", dict(push_offset=1e300), "push_offset must be <="),
        ("QuadrupedSRB-v0", dict(mass_scale=(1e300, 1e300)), "mass_scale must have max <="),
        ("Quadruped-v0", dict(motor_strength=(1.0, 1e300)), "motor_strength must have max <="),
    ],
)
def test_an_argument_the_env_would_ignore_or_overflow_is_refused(env_id, kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make(f"so3loco/{env_id}", **kwargs)


def test_the_same_arguments_in_range_are_taken_where_they_apply():
    gym.make("so3loco/Quadruped-v0", joint_kp=10.0, joint_kd=0.5, joint_scale=0.2).close()
    gym.make(
        "so3loco/QuadrupedSRB-v0",
        gait="trot",
        push_force=(0.0, 1e4),
        push_offset=0.1,
        mass_scale=(0.5, 2.0),
    ).close()
