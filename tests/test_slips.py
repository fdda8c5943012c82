"""One-line slips the suite let through, each caught here by reading the documented behaviour
(not the code's own constants): a model file's friction coefficient, a motor's gear, the
flight's tuck, the frame's size bounds, the joint PD's gains."""

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import so3loco.envs  # noqa: F401
from so3loco.envs import robot_from_mjcf

_MODEL = """
<mujoco>
  <compiler angle="radian"/>
  <worldbody>
    <body name="trunk" pos="0 0 0.3">
      <freejoint/>
      <geom type="box" size="0.2 0.1 0.05" mass="10"/>
      {legs}
    </body>
  </worldbody>
  <actuator>{actuators}</actuator>
  <keyframe><key name="home" qpos="0 0 0.3 1 0 0 0 {bent}"/></keyframe>
</mujoco>
"""
_LEG = """
      <body name="hip{i}" pos="{x} {y} 0">
        <joint name="j{i}a" axis="0 1 0" range="-1 1"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.125" size="0.02" mass="0.25"/>
        <body name="shank{i}" pos="0 0 -0.125">
          <joint name="j{i}b" axis="0 1 0" range="-1.5 1.5"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.125" size="0.02" mass="0.25"/>
          <body name="foot{i}" pos="0 0 -0.125">
            <geom type="sphere" size="0.02" mass="0.05" friction="{friction} 0.005 0.0001"/>
          </body>
        </body>
      </body>"""


def _model(tmp_path, friction=1.0, gear=1.0, ctrl=50.0):
    corners = [(0.2, 0.1), (0.2, -0.1), (-0.2, 0.1), (-0.2, -0.1)]
    legs = "".join(
        _LEG.format(i=i, x=x, y=y, friction=friction) for i, (x, y) in enumerate(corners)
    )
    joints = [f"j{i}{part}" for i in range(4) for part in "ab"]
    acts = "".join(f'<motor joint="{j}" gear="{gear}" ctrlrange="-{ctrl} {ctrl}"/>' for j in joints)
    text = _MODEL.format(legs=legs, actuators=acts, bent=" ".join(["0.5 -1.0"] * 4))
    path = tmp_path / f"robot_{friction}_{gear}_{ctrl}.xml"
    path.write_text(text)
    return path


def test_a_model_files_mu_is_its_feet_friction_over_root_two(tmp_path):
    """The NMPC's pyramid inscribed in MuJoCo's elliptic cone: mu = friction / sqrt(2)
    (docs/environments.md), not the friction itself."""
    for friction in (0.8, 1.2):
        robot = robot_from_mjcf(_model(tmp_path, friction=friction), "slip_mu")
        assert robot.mu == pytest.approx(friction / math.sqrt(2.0), rel=1e-12)


def test_a_motors_gear_multiplies_its_control_range(tmp_path):
    """A motor of gear g and control range ±c gives ±g c N m: the robot read from it, and
    the model the articulated fidelity builds (gear 1, range ±g c), are those of gear 1 and
    ±g c."""
    from so3loco.controller import GROUND
    from so3loco.controller.terrain import FlatTerrain
    from so3loco.envs.fidelity.articulated_fidelity import LegDesign
    from so3loco.envs.fidelity.leg_parts import build_from_file
    from so3loco.envs.fidelity.mjcf_robot import mjcf_report

    geared = mjcf_report(_model(tmp_path, gear=10.0, ctrl=5.0), "slip_gear")
    plain = mjcf_report(_model(tmp_path, gear=1.0, ctrl=50.0), "slip_gear")
    assert geared.robot.f_max == pytest.approx(plain.robot.f_max, rel=1e-12)
    weak = mjcf_report(_model(tmp_path, gear=1.0, ctrl=45.0), "slip_gear")
    assert weak.robot.f_max < plain.robot.f_max  # the bound does depend on the torque
    model, parts = build_from_file(geared, GROUND, 1e-3, LegDesign(), FlatTerrain(GROUND))
    acts = parts.acts.ravel()
    np.testing.assert_allclose(model.actuator_ctrlrange[acts], [[-50.0, 50.0]] * len(acts))
    np.testing.assert_allclose(model.actuator_gear[acts, 0], 1.0)


@pytest.mark.slow
def test_the_flight_tucks_each_leg_to_a_fifth_of_the_leg_length():
    """In a flight each leg is pulled in to 0.2 x the leg length along itself (not to 0.2 m:
    the back-flip robot's legs are 0.4 m long)."""
    env = gym.make("so3loco/QuadrupedBackflip-v0")
    env.reset(seed=0)
    loop = env.unwrapped.loop
    zero = np.zeros(env.action_space.shape)
    for _ in range(200):
        if loop.run.maneuver.airborne(loop.clock):
            break
        env.step(zero)
    assert loop.run.maneuver.airborne(loop.clock), "the flip never took off"
    flight = loop.followed_swing()
    hips = loop.robot.hip_array
    reach = np.linalg.norm(flight.tucked - hips, axis=1)
    np.testing.assert_allclose(reach, 0.2 * loop.robot.leg_length, rtol=1e-9)
    assert abs(loop.robot.leg_length - 1.0) > 0.05  # 0.2 m would differ


@pytest.mark.parametrize("name, largest", [("width", 1920), ("height", 1080)])
def test_the_frame_takes_up_to_full_hd_and_no_more(name, largest):
    env = gym.make("so3loco/QuadrupedSRB-v0", render_mode="rgb_array", **{name: largest})
    assert env.unwrapped.config.frame[0 if name == "width" else 1] == largest
    env.close()
    with pytest.raises(ValueError, match=rf"{name} must be an integer in \[16, {largest}\]"):
        gym.make("so3loco/QuadrupedSRB-v0", **{name: largest + 1})


def test_the_joint_pd_mode_applies_kp_to_the_error_and_kd_to_the_rate(monkeypatch):
    """Through the action mode: every physics step's torque is K_p (q* − q) − K_d q̇ with
    q* = q_nom + joint_scale a, for gains told apart (K_p = 30, K_d = 2)."""
    env = gym.make(
        "so3loco/Quadruped-v0", action_mode="joint_pd", joint_kp=30.0, joint_kd=2.0, joint_scale=0.3
    )
    env.reset(seed=0)
    fid = env.unwrapped.fidelity
    qadr, dofs, acts = fid.parts.qadr.ravel(), fid.parts.dofs.ravel(), fid.parts.acts.ravel()
    seen = []
    step = mujoco.mj_step

    def recording(m, d):
        seen.append((d.qpos[qadr].copy(), d.qvel[dofs].copy(), d.ctrl[acts].copy()))
        step(m, d)

    monkeypatch.setattr(mujoco, "mj_step", recording)
    a = np.linspace(-0.5, 0.5, env.action_space.shape[0])
    env.step(a)
    target = fid.nominal_joints + 0.3 * a
    assert len(seen) == 25
    for q, qd, ctrl in seen:
        np.testing.assert_allclose(ctrl, 30.0 * (target - q) - 2.0 * qd, rtol=1e-12, atol=1e-9)
    assert any(np.abs(qd).max() > 0.1 for _, qd, _ in seen)  # the rate term was exercised


def test_the_reach_of_a_many_jointed_leg_is_found_in_a_bounded_number_of_poses(monkeypatch):
    """A leg of 8 joints was sampled on 9⁸ poses (over two minutes); the grid is bounded and
    refined joint by joint, and still finds the straight leg's reach."""
    from so3loco.envs.fidelity import mjcf_robot

    links = (
        "".join(
            f'<body name="l{k}" pos="0 0 {-0.05 if k else 0}"><joint name="j{k}" axis="0 1 0" '
            f'range="-1 1"/><geom type="capsule" fromto="0 0 0 0 0 -0.05" size="0.01" mass="0.1"/>'
            for k in range(8)
        )
        + '<body name="foot" pos="0 0 -0.05"><geom type="sphere" size="0.01"/></body>'
        + "</body>" * 8
    )
    model = mujoco.MjModel.from_xml_string(
        f"<mujoco><worldbody><body name='trunk'><freejoint/><geom type='box' size='.1 .1 .1'/>"
        f"{links}</body></worldbody></mujoco>"
    )
    calls = []
    kinematics = mujoco.mj_kinematics
    monkeypatch.setattr(mujoco, "mj_kinematics", lambda m, d: (calls.append(1), kinematics(m, d)))
    chain = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"j{k}") for k in range(8)]
    foot = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "foot")
    reach = mjcf_robot._reach(model, chain, foot)
    assert reach == pytest.approx(0.4, abs=1e-9)  # 8 links of 5 cm, straight
    assert len(calls) <= 2 * (mjcf_robot.MAX_REACH_POSES + 2 * 8 * 9)


def test_a_model_that_includes_a_file_outside_its_folder_is_refused(tmp_path):
    from so3loco.envs import register_mjcf_robot

    good = _model(tmp_path)
    (tmp_path / "outside.xml").write_text("<mujoco/>")
    folder = tmp_path / "robot"
    folder.mkdir()
    text = good.read_text().replace("<mujoco>", '<mujoco><include file="../outside.xml"/>', 1)
    (folder / "robot.xml").write_text(text)
    with pytest.raises(ValueError, match=r"includes '../outside.xml', outside the model's folder"):
        register_mjcf_robot(folder / "robot.xml", "slip_include")
    (folder / "parts.xml").write_text('<mujoco><option timestep="0.002"/></mujoco>')
    inside = good.read_text().replace("<mujoco>", '<mujoco><include file="parts.xml"/>', 1)
    (folder / "robot.xml").write_text(inside)
    assert robot_from_mjcf(folder / "robot.xml", "slip_include").n_legs == 4


def _probe_model(tmp_path, trunk_extra="", world_extra="", key=None):
    corners = [(0.2, 0.1), (0.2, -0.1), (-0.2, 0.1), (-0.2, -0.1)]
    legs = "".join(_LEG.format(i=i, x=x, y=y, friction=1.0) for i, (x, y) in enumerate(corners))
    joints = [f"j{i}{part}" for i in range(4) for part in "ab"]
    acts = "".join(f'<motor joint="{j}" ctrlrange="-50 50"/>' for j in joints)
    bent = " ".join(["0.5 -1.0"] * 4)
    text = _MODEL.format(legs=legs + trunk_extra, actuators=acts, bent=bent)
    if key is not None:
        text = text.replace(f'qpos="0 0 0.3 1 0 0 0 {bent}"', f'qpos="{key}"')
    text = text.replace("<worldbody>", "<worldbody>" + world_extra)
    path = tmp_path / "probe.xml"
    path.write_text(text)
    return path


_SPHERE = '<geom type="sphere" size="0.01" mass="{}"/>'
_ANTENNA = '<body name="antenna" pos="0 0 0.1">' + _SPHERE.format(0.01) + "</body>"
_CRATE = '<geom name="crate" type="box" pos="1 0 0" size="0.2 0.2 0.2"/>'
_MISREAD_MODELS = {
    "foot twice": (
        {},
        ("foot0", "foot0", "foot1", "foot2"),
        r"feet name the same body more than once: \['foot0'\]",
    ),
    "short keyframe": (
        dict(key="0 0 0.3 1 0 0 0 0.5 -1.0"),
        None,
        "keyframe 'home' gives 9 qpos values, the model has 15",
    ),
    "nan mass": (dict(trunk_extra=_SPHERE.format("nan")), None, "has mass='nan', not a finite"),
    "inf mass": (dict(trunk_extra=_SPHERE.format("inf")), None, "has mass='inf', not a finite"),
    "extra leaf": (
        dict(trunk_extra=_ANTENNA),
        None,
        r"foot 'antenna' has no joint \(a leaf body taken for a foot\? name the feet: "
        r"feet=\['foot0', 'foot1', 'foot2', 'foot3'\]\)",
    ),
    "mass over the hips": (
        dict(trunk_extra='<geom type="sphere" pos="0 0 0.4" size="0.05" mass="30"/>'),
        None,
        r"its COM stands 0\.5\d\d m over the feet, beyond the legs' reach 0\.250 m: the hips "
        r"sit 0\.2\d\d m below the COM",
    ),
    "straight legs": (
        dict(key="0 0 0.3 1 0 0 0 " + " ".join(["0 0"] * 4)),
        None,
        "bound no vertical force at the standing pose .*legs straight under their hips",
    ),
    "folded legs": (
        dict(key="0 0 0.3 1 0 0 0 " + " ".join(["0.5 1.5"] * 4)),
        None,
        r"its COM stands 0\.0\d\d m over the feet, under 0\.3 × the legs' reach",
    ),
    "keyframe out of range": (
        dict(key="0 0 0.3 1 0 0 0 " + " ".join(["0.5 -1.0"] * 3 + ["0.5 -1.7"])),
        None,
        r"keyframe 'home' puts joint 'j3b' at -1\.7, outside its range \[-1\.5, 1\.5\]",
    ),
    "world box": (
        dict(world_extra=_CRATE),
        None,
        "the world holds 'crate' .*which the planner does not see",
    ),
}


@pytest.mark.parametrize("probe", sorted(_MISREAD_MODELS))
def test_a_model_file_the_planner_would_misread_is_refused_naming_the_fix(tmp_path, probe):
    from so3loco.envs import register_mjcf_robot

    changes, feet, said = _MISREAD_MODELS[probe]
    with pytest.raises(ValueError, match=said):
        register_mjcf_robot(
            _probe_model(tmp_path, **changes), "slip_probe", feet=feet, replace=True
        )


def test_a_lowered_principal_moment_passes_mujocos_rigid_body_check():
    """Mini Cheetah's free-leg moments, lowered as A + B, were −6e-17 short of MuJoCo's
    A + B ≥ C after rounding: its SRB id did not build."""
    import mujoco

    from so3loco.envs.fidelity.mjcf_robot import rigid_diagonal

    given = (0.0655915702035926, 0.23387445959665007, 0.5)
    lowered = rigid_diagonal(given)
    assert lowered[2] == pytest.approx(given[0] + given[1], rel=1e-8)
    assert tuple(lowered[:2]) == given[:2]
    assert tuple(rigid_diagonal((0.2, 0.3, 0.4))) == (0.2, 0.3, 0.4)  # a rigid body's: kept
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(name="trunk", mass=12.5, inertia=list(lowered))
    body.add_freejoint()
    body.add_geom(size=[0.1, 0, 0])
    spec.compile()
