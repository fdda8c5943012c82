"""The RL interface's options: optional observation blocks, privileged information for an
asymmetric critic, and commands that change during an episode."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import so3loco.envs  # noqa: F401
from so3loco.envs import LeggedEnv

SRB, ARTICULATED = "so3loco/QuadrupedSRB-v0", "so3loco/Quadruped-v0"


def test_optional_blocks_follow_the_base_blocks_and_change_nothing_else():
    plain = gym.make(ARTICULATED, action_mode="residual", command=(0.5, 0.0, 0.0)).unwrapped
    rich = gym.make(
        ARTICULATED,
        action_mode="residual",
        command=(0.5, 0.0, 0.0),
        obs_blocks=("joints", "last_action"),
    ).unwrapped
    base = plain.observation_space.shape[0]
    lay = rich.obs_layout
    assert list(lay)[: len(plain.obs_layout)] == list(plain.obs_layout)
    assert lay["joints"] == slice(base, base + 24) and lay["last_action"] == slice(
        base + 24, base + 36
    )
    assert rich.observation_space.shape == (base + 36,)
    a, _ = plain.reset(seed=2)
    b, _ = rich.reset(seed=2)
    np.testing.assert_array_equal(a, b[:base])
    np.testing.assert_array_equal(b[lay["last_action"]], 0.0)
    rng = np.random.default_rng(0)
    for _ in range(5):
        action = rng.uniform(-0.2, 0.2, 12).astype(np.float32)
        a = plain.step(action)[0]
        b = rich.step(action)[0]
        np.testing.assert_array_equal(a, b[:base])
        np.testing.assert_array_equal(b[lay["last_action"]], action)
        angles, rates = rich.fidelity.joint_state()
        np.testing.assert_array_equal(
            b[lay["joints"]], np.concatenate([angles, rates]).astype(np.float32)
        )
    assert np.ptp(b[lay["joints"]][:12]) > 0.1  # abduction, hip and knee angles differ


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(obs_blocks=("joints",)), ValueError, "needs an articulated id"),
        (
            dict(obs_blocks=("lidar",)),
            ValueError,
            r"valid: \['joints', 'last_action', 'height_scan'\]",
        ),
        (dict(obs_blocks="joints"), TypeError, "tuple of block names"),
        (dict(obs_blocks=("last_action", "last_action")), ValueError, "twice"),
        (dict(privileged_info="yes"), TypeError, "privileged_info"),
        (dict(command_interval=0.0), ValueError, "command_interval"),
        (dict(command_interval=1.0, command=(0.5, 0.0, 0.0)), ValueError, "command=None"),
    ],
)
def test_bad_interface_options_are_named(kwargs, error, match):
    with pytest.raises(error, match=match):
        LeggedEnv(**kwargs)


@pytest.mark.parametrize(
    "env_id, kwargs",
    [
        (ARTICULATED, dict(obs_blocks=("joints", "last_action"), privileged_info=True)),
        (SRB, dict(obs_blocks=("last_action",), privileged_info=True, command_interval=0.1)),
    ],
)
def test_check_env_passes_with_the_options(env_id, kwargs):
    env = gym.make(env_id, action_mode="residual", expert_labels=True, **kwargs)
    check_env(env.unwrapped, skip_render_check=True)


def test_privileged_information_is_what_the_simulation_drew_and_applied():
    env = gym.make(
        SRB,
        action_mode="residual",
        mass_scale=(1.2, 1.4),
        push_force=(50.0, 50.0),
        push_interval=0.05,
        push_duration=0.05,
        privileged_info=True,
    ).unwrapped
    _, info = env.reset(seed=3)
    nominal = LeggedEnv().fidelity.model.body("trunk").mass[0]
    scale = info["privileged"]["mass_scale"]
    assert 1.2 <= scale <= 1.4
    assert env.fidelity.model.body("trunk").mass[0] == pytest.approx(scale * nominal, rel=1e-12)
    np.testing.assert_array_equal(info["privileged"]["contact_forces"], 0.0)  # nothing acted yet
    for _ in range(4):
        _, _, _, _, info = env.step(np.zeros(12))
    priv = info["privileged"]
    np.testing.assert_array_equal(priv["contact_forces"], info["forces"])
    np.testing.assert_array_equal(priv["push_force"], info["push_force"])
    assert np.linalg.norm(priv["push_force"]) == pytest.approx(50.0)
    assert set(priv) == {"mass_scale", "push_force", "push_torque", "contact_forces", "height_scan"}
    np.testing.assert_allclose(priv["height_scan"], env.state.p[2], atol=1e-12)  # flat ground
    legs = gym.make(
        ARTICULATED, friction=(0.4, 0.5), motor_strength=(0.8, 0.9), privileged_info=True
    )
    p = legs.reset(seed=0)[1]["privileged"]
    assert 0.4 <= p["friction"] <= 0.5 and 0.8 <= p["motor_strength"] <= 0.9
    assert p["mass_scale"] == p["leg_mass_scale"] == 1.0
    assert "privileged" not in gym.make(SRB).reset(seed=0)[1]


def _run_commands(seed, steps=25):
    env = gym.make(SRB, action_mode="residual", command_interval=0.25).unwrapped
    env.reset(seed=seed)
    seen = [env.command]
    for _ in range(steps):
        _, _, _, _, info = env.step(np.zeros(12))
        seen.append(env.command)
    return seen, info


def test_the_command_is_resampled_every_interval_and_the_same_for_a_seed():
    seen, _ = _run_commands(4)
    # 0.25 s = 10 periods: the command changes after steps 10 and 20, and only then
    changes = [k for k in range(1, len(seen)) if seen[k] != seen[k - 1]]
    assert changes == [10, 20]
    assert _run_commands(4)[0] == seen
    assert _run_commands(5)[0] != seen


def test_set_command_takes_effect_in_the_observation_the_solve_and_the_next_reward():
    env = gym.make(SRB, action_mode="residual", command=(0.5, 0.0, 0.0)).unwrapped
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros(12))
    before = env.controller.workspace.last.copy()  # the plan solved for the old command
    env.set_command((1.0, 0.0, 0.2))
    assert not np.array_equal(before, env.controller.workspace.last)  # solved again, at once
    assert (env.command.vx, env.command.vy, env.command.yaw_rate) == (1.0, 0.0, 0.2)
    obs, _, _, _, info = env.step(np.zeros(12))
    np.testing.assert_array_equal(obs[env.obs_layout["command"]], np.float32([1.0, 0.0, 0.2]))
    np.testing.assert_array_equal(info["command"], [1.0, 0.0, 0.2])
    # a bad command changes nothing
    with pytest.raises(TypeError, match="command must be 3 numbers"):
        env.set_command("fast")
    assert env.command.vx == 1.0
    stand = gym.make(SRB, gait="stand").unwrapped
    stand.reset(seed=0)
    with pytest.raises(ValueError, match="never lifts a foot"):
        stand.set_command((0.3, 0.0, 0.0))
    with pytest.raises(RuntimeError, match="reset"):
        gym.make(SRB).unwrapped.set_command((0.1, 0.0, 0.0))


def test_the_package_has_no_import_cycle_not_even_inside_functions():
    """Every ``import`` of one package module by another, at the top or inside a function,
    is an edge; the graph has no cycle (data flows one way)."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    mods = {}
    for pkg in ("controller", "envs", "policies", "train"):
        for f in (root / pkg).rglob("*.py"):
            parts = f.relative_to(root).with_suffix("").parts
            mods[".".join(("so3loco", *parts[: -1 if f.stem == "__init__" else None]))] = f
    graph = {m: set() for m in mods}
    for m, f in mods.items():
        pkg = m if f.stem == "__init__" else m.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1] if node.level else []
                target = ".".join(base + ([node.module] if node.module else []))
                subs = [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in mods]
                names = subs if len(subs) == len(node.names) else [target, *subs]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            graph[m].update(n for n in names if n in mods and n != m)
    state = {}

    def visit(m, path):
        state[m] = "open"
        for n in sorted(graph[m]):
            assert state.get(n) != "open", "import cycle: " + " -> ".join([*path, m, n])
            if n not in state:
                visit(n, [*path, m])
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m, [])


def test_the_controller_is_pure_numerics_and_data_flows_one_way():
    """No module of ``controller/`` imports MuJoCo, Gymnasium or another so3loco folder, and
    ``envs/`` none of ``policies/`` or ``train/``, at the top or inside a function."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    banned = {
        "controller": ("mujoco", "gymnasium", "so3loco.envs", "so3loco.policies", "so3loco.train"),
        "envs": ("so3loco.policies", "so3loco.train"),
    }
    seen = 0
    for folder, names in banned.items():
        for f in (root / folder).rglob("*.py"):
            seen += 1
            package = ["so3loco", *f.relative_to(root).parts[:-1]]
            for node in ast.walk(ast.parse(f.read_text())):
                if isinstance(node, ast.ImportFrom):
                    base = package[: len(package) - node.level + 1] if node.level else []
                    targets = [".".join(base + ([node.module] if node.module else []))]
                elif isinstance(node, ast.Import):
                    targets = [a.name for a in node.names]
                else:
                    continue
                for t in targets:
                    assert not any(t == n or t.startswith(n + ".") for n in names), (
                        f"{f.relative_to(root)} imports {t}"
                    )
    assert seen > 40  # the rooms' modules are found


def test_every_env_argument_is_declared_once_and_the_manual_table_follows_it():
    import inspect

    from so3loco.envs import LeggedEnv, env_config
    from so3loco.envs.env_config import FIDELITIES, SURFACES

    names = [a.name for a in env_config.ARGUMENTS]
    assert len(set(names)) == len(names)
    params = inspect.signature(LeggedEnv).parameters
    assert list(params) == names
    assert all(params[a.name].default == a.default for a in env_config.ARGUMENTS)
    doc = LeggedEnv.__doc__
    assert env_config.arguments_table() in doc  # the table as the declarations give it now
    table = doc[doc.index("## Arguments") : doc.index("## Info")]
    rows = [line.split("|")[1].strip() for line in table.splitlines() if line.startswith("| ")]
    assert rows[1:] == names  # the header, then one row per argument in order
    by_name = {a.name: a for a in env_config.ARGUMENTS}
    assert set(by_name["surface"].valid()) == set(SURFACES)
    assert set(by_name["fidelity"].valid()) == set(FIDELITIES)
    with pytest.raises(TypeError, match="unexpected keyword arguments \\['speed'\\]"):
        LeggedEnv(speed=1.0)


def test_the_env_keeps_its_checked_arguments_as_one_frozen_config():
    """``env.config`` is the arguments as checked (canonical values), frozen; its fields
    remake the same config, and a bad one is refused by the config before any env exists."""
    import dataclasses

    from so3loco.envs.env_config import ARGUMENTS, EnvConfig

    env = gym.make("so3loco/QuadrupedSRB-v0", command=[0.5, 0, 0], vx_range=[0, 1.0])
    config = env.unwrapped.config
    assert isinstance(config, EnvConfig)
    assert [f.name for f in dataclasses.fields(config)] == [a.name for a in ARGUMENTS]
    assert config.command == (0.5, 0.0, 0.0) and config.vx_range == (0.0, 1.0)
    assert config.foothold_hip == "commanded" and config.robot == "quadruped"
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.command = (1.0, 0.0, 0.0)
    again = EnvConfig(**{f.name: getattr(config, f.name) for f in dataclasses.fields(config)})
    assert again == config
    with pytest.raises(ValueError, match="residual_scale"):
        EnvConfig(residual_scale=-1.0)
    env.close()


def test_the_gymnasium_the_suite_runs_against_is_pinned():
    from importlib.metadata import version
    from pathlib import Path

    pins = Path(__file__).resolve().parents[1].joinpath("constraints.txt").read_text()
    assert f"gymnasium=={version('gymnasium')}" in pins.splitlines()


@pytest.mark.parametrize("env_id", ["so3loco/QuadrupedSRB-v0", "so3loco/Quadruped-v0"])
def test_each_fidelity_answers_the_fidelity_protocol(env_id):
    """The env asks its simulation only what :class:`Fidelity` declares."""
    import typing

    from so3loco.envs.fidelity.base import Fidelity

    env = gym.make(env_id)
    fidelity = env.unwrapped.fidelity
    assert isinstance(fidelity, Fidelity)
    declared = set(typing.get_type_hints(Fidelity)) | {
        n for n in vars(Fidelity) if not n.startswith("_")
    }
    assert all(hasattr(fidelity, n) for n in declared), declared - set(dir(fidelity))
    env.close()
