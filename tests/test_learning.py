"""Policies and training commands, on tiny budgets."""

import json
import os

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

import so3loco.envs  # noqa: E402, F401
from so3loco.policies import NMPCExpert  # noqa: E402
from so3loco.policies.student import (
    fit_bc,
    load_student,
    make_student,
    numpy_actor,
    ppo_from_student,
)
from so3loco.train import cli  # noqa: E402
from so3loco.train.dagger import save_student  # noqa: E402
from so3loco.train.machine import torch_threads_beside  # noqa: E402


def test_expert_predict_reproduces_the_nmpc_forces():
    env = gym.make(
        "so3loco/QuadrupedSRB-v0", action_mode="grf", expert_labels=True, command=(1.0, 0, 0)
    )
    obs, info = env.reset(seed=0)
    expert = NMPCExpert(env)
    action, state = expert.predict(obs)
    assert state is None
    np.testing.assert_allclose(action, info["expert_action"])
    forces = env.unwrapped.forces_from_action(action)
    np.testing.assert_allclose(forces, env.unwrapped.loop.solution.u0, rtol=0, atol=1e-6 * 666)


def test_expert_works_with_sb3_evaluate_policy():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy

    venv = make_vec_env(
        "so3loco/QuadrupedSRB-v0",
        n_envs=2,
        seed=0,
        env_kwargs=dict(
            action_mode="grf", expert_labels=True, command=(1.0, 0, 0), max_episode_steps=20
        ),
    )
    mean, _ = evaluate_policy(NMPCExpert(venv), venv, n_eval_episodes=2)
    assert mean > 10.0  # 20 steps upright: alive and tracking terms


def test_bc_fits_a_known_map_and_the_numpy_actor_matches_predict(tmp_path):
    env = gym.make("so3loco/QuadrupedSRB-v0")
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(2000, env.observation_space.shape[0])).astype(np.float32)
    W = rng.normal(size=(12, obs.shape[1])) * 0.1
    acts = np.tanh(obs @ W.T).astype(np.float32) * 0.8
    policy = make_student(env.observation_space, env.action_space, net_arch=(64, 64))
    losses = fit_bc(policy, obs, acts, epochs=15)
    assert losses[-1] < losses[0] - 1.0
    pred = policy.predict(obs[:200], deterministic=True)[0]
    assert np.mean((pred - acts[:200]) ** 2) < 0.05
    path = save_student(policy, tmp_path / "s.zip")
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask  # not mkstemp's private 0600
    again = load_student(path)
    np.testing.assert_allclose(
        again.predict(obs[:5], deterministic=True)[0], pred[:5], rtol=0, atol=1e-6
    )
    fast = numpy_actor(again)
    np.testing.assert_allclose(np.stack([fast(o) for o in obs[:5]]), pred[:5], rtol=0, atol=1e-5)


def test_ppo_starts_from_the_student_and_fine_tunes_it():
    env = gym.make("so3loco/QuadrupedSRB-v0", action_mode="grf", max_episode_steps=40)
    student = make_student(env.observation_space, env.action_space, net_arch=(32, 32))
    obs = np.stack([env.reset(seed=s)[0] for s in range(8)])
    before = student.predict(obs, deterministic=True)[0]
    model = ppo_from_student(student, env, n_steps=64, batch_size=32, n_epochs=1, seed=0)
    np.testing.assert_allclose(model.predict(obs, deterministic=True)[0], before, rtol=0, atol=1e-6)
    model.learn(total_timesteps=64)
    after = model.predict(obs, deterministic=True)[0]
    assert not np.allclose(after, before, atol=1e-6)  # PPO's update moved the student's actor
    other = gym.make("so3loco/MonopodSRB-v0", action_mode="grf")
    with pytest.raises(ValueError, match="the student acts on"):
        ppo_from_student(student, other)


def test_train_dagger_tiny_then_eval(tmp_path, capsys):
    out = tmp_path / "dagger"
    assert (
        cli.main(["train", "dagger", "QuadrupedSRB-v0", "--tiny", "--quiet", "--out", str(out)])
        == 0
    )
    hist = json.loads((out / "train.json").read_text())["history"]
    assert len(hist) == 2 and hist[-1]["samples"] > hist[0]["samples"]
    res = tmp_path / "eval.json"
    assert (
        cli.main(
            [
                "eval",
                str(out / "student.zip"),
                "QuadrupedSRB-v0",
                "--episodes",
                "1",
                "--seconds",
                "0.5",
                "--quiet",
                "--json",
                str(res),
            ]
        )
        == 0
    )
    r = json.loads(res.read_text())
    assert {"policy", "expert", "return_fraction", "speedup_per_action"} <= set(r)
    assert r["expert"]["episodes"] == r["policy"]["episodes"] == 1
    assert r["training"]["algo"] == "dagger" and r["training"]["samples"] == hist[-1]["samples"]
    printed = capsys.readouterr().out
    assert f"speed-up per action {r['speedup_per_action']:.3g}x" in printed  # not "0x"
    # no id, no task flags: the task is the run's (train.json), and said
    config = json.loads((out / "train.json").read_text())["config"]
    assert config["speed"] == 1.5  # unset at training: the top of the quadruped's v_x range
    assert cli.main(["eval", str(out / "student.zip"), "--episodes", "1", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert (
        f"task: QuadrupedSRB-v0, gait default, 1.5 m/s, pushes up to 0 N, "
        f"{config['seconds']} s episodes" in printed
    )

    table = tmp_path / "tables.md"
    png = tmp_path / "comparison.png"
    args = ["report-learning", str(res), str(res), "--out", str(table), "--png", str(png)]
    assert cli.main(args) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    text = table.read_text()
    rows = [line for line in text.splitlines() if line.startswith("| ")]
    assert len(rows) == 4  # header, NMPC, the same eval twice: one setting, one table
    assert rows[1].startswith("| NMPC alone | " + f"{r['expert']['mean_return']:.1f}")
    assert f"{100 * r['return_fraction']:.1f} %" in rows[2]
    (tmp_path / "other.json").write_text(json.dumps({"policy": {}}))
    assert cli.main(["report-learning", str(tmp_path / "other.json")]) == 2
    assert "rerun the eval" in capsys.readouterr().err


def test_train_residual_tiny_saves_and_reloads(tmp_path):
    out = tmp_path / "ppo"
    assert (
        cli.main(
            [
                "train",
                "residual",
                "QuadrupedSRB-v0",
                "--tiny",
                "--quiet",
                "--out",
                str(out),
                "--mass-scale",
                "1.3",
            ]
        )
        == 0
    )
    for name in ("model.zip", "vecnormalize.pkl", "train.json"):
        assert (out / name).exists()
    assert any((out / "checkpoints").iterdir())
    from so3loco.train.residual import load_residual
    from so3loco.train.rollout import make_env

    env = make_env("QuadrupedSRB-v0", "residual", seconds=0.5)
    act, meta = load_residual(out, env)
    obs, info = env.reset(seed=0)
    a1, a2 = act(obs, info), act(obs, info)
    np.testing.assert_array_equal(a1, a2)  # deterministic reload
    assert a1.shape == (12,)
    assert meta["config"]["env_kwargs"] == [["mass_scale", [1.3, 1.3]]]
    # the default 2 envs step in one process per core: torch gets the cores they leave
    assert meta["torch_threads"] == torch_threads_beside(min(2, os.cpu_count()))
    assert len(meta["machine_spin_s"]) == 2 and min(meta["machine_spin_s"]) > 0.0
    png = tmp_path / "curves.png"
    assert cli.main(["plot-learning", "--rl", str(out), "--out", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    from so3loco.train.plots import steps_to_return

    assert steps_to_return(out, -np.inf) > 0 and steps_to_return(out, np.inf) is None


def test_torch_gets_the_cores_the_env_processes_leave_and_its_count_back(tmp_path, monkeypatch):
    import torch

    from so3loco.train.residual import ResidualConfig, train_residual

    monkeypatch.setattr(os, "cpu_count", lambda: 4)
    assert torch_threads_beside(1) == 4 and torch_threads_beside(3) == 2
    assert torch_threads_beside(8) == 1
    assert ResidualConfig(n_envs=8, workers=3).threads == 2
    assert ResidualConfig(n_envs=8).threads == 1  # one env process per core
    assert ResidualConfig(n_envs=1).threads == 4
    assert ResidualConfig(n_envs=8, torch_threads=3).threads == 3
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="torch_threads must be an integer >= 1"):
            ResidualConfig(torch_threads=bad)
    # PPO's update takes ppo_rollout steps over all envs, whatever their count
    assert ResidualConfig(n_envs=2).ppo_steps == 1024
    assert ResidualConfig(n_envs=16).ppo_steps == 128
    assert ResidualConfig(n_envs=3, ppo_rollout=100).ppo_steps == 34
    for bad in (0, -5, 2.5, True):
        with pytest.raises(ValueError, match="ppo_rollout must be an integer >= 1"):
            ResidualConfig(ppo_rollout=bad)
    monkeypatch.undo()
    before = torch.get_num_threads()
    seen = []
    from so3loco.train import residual

    new_model = residual._new_model

    def spy(*args):
        seen.append(torch.get_num_threads())
        model = new_model(*args)
        assert model.n_steps == args[0].ppo_steps == 2048  # one env: the whole rollout
        return model

    monkeypatch.setattr(residual, "_new_model", spy)
    cfg = ResidualConfig(
        timesteps=64,
        n_envs=1,
        seconds=0.5,
        torch_threads=1,
        checkpoint_every=10**6,
        out=str(tmp_path),
    )
    train_residual(cfg, progress=False)
    assert seen == [1] and torch.get_num_threads() == before


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_residual_model_reloads_with_the_same_actions(tmp_path, algo):
    import pickle

    from so3loco.train.residual import ResidualConfig, load_residual, train_residual
    from so3loco.train.rollout import make_env

    cfg = ResidualConfig(
        algo=algo, timesteps=256, n_envs=1, seconds=0.5, checkpoint_every=10**6, out=str(tmp_path)
    )
    model = train_residual(cfg, progress=False)
    env = make_env("QuadrupedSRB-v0", "residual", speed=1.0, seconds=0.5)
    act, meta = load_residual(tmp_path, env)
    assert meta["config"]["algo"] == algo
    with open(tmp_path / "vecnormalize.pkl", "rb") as fh:
        norm = pickle.load(fh)
    for seed in range(3):
        obs, info = env.reset(seed=seed)
        trained, _ = model.predict(norm.normalize_obs(obs).astype(np.float32), deterministic=True)
        np.testing.assert_allclose(act(obs, info), trained, rtol=0, atol=1e-6)


def test_rollout_dataset_is_minari_and_atomic(tmp_path, monkeypatch):
    minari = pytest.importorskip("minari")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))
    assert (
        cli.main(
            [
                "rollout",
                "QuadrupedSRB-v0",
                "--speed",
                "1.0",
                "--episodes",
                "2",
                "--seconds",
                "0.25",
                "--quiet",
                "--out",
                str(tmp_path / "r"),
                "--dataset",
                "so3loco/test-v0",
            ]
        )
        == 0
    )
    ds = minari.load_dataset("so3loco/test-v0")
    assert ds.total_episodes == 2 and ds.total_steps == 20
    ep = next(ds.iterate_episodes())
    assert "mpc_solve_ms" in ep.infos and np.all(np.isfinite(ep.infos["mpc_solve_ms"]))
    assert np.all(np.abs(ep.actions) <= 1.0)
    # no staging folder is left behind, and a second write of the same name is refused
    left = sorted(p.name for p in (tmp_path / "datasets" / "so3loco").iterdir())
    assert left == [".test-v0.lock", "test-v0"]
    assert (
        cli.main(
            [
                "rollout",
                "QuadrupedSRB-v0",
                "--episodes",
                "1",
                "--seconds",
                "0.25",
                "--quiet",
                "--out",
                str(tmp_path / "r2"),
                "--dataset",
                "so3loco/test-v0",
            ]
        )
        == 2
    )
    from so3loco.train import cli as c

    assert (
        c.main(
            [
                "train",
                "bc",
                "QuadrupedSRB-v0",
                "--dataset",
                "so3loco/test-v0",
                "--tiny",
                "--quiet",
                "--out",
                str(tmp_path / "bc"),
            ]
        )
        == 0
    )
    assert (tmp_path / "bc" / "student.zip").exists()


def test_training_prints_the_episodes_return_and_length_each_rollout(tmp_path, capsys):
    """As SB3 users expect: every rollout's end prints the mean episode return and length
    (it printed only a bar); --quiet prints neither."""
    args = [
        "train",
        "residual",
        "QuadrupedSRB-v0",
        "--tiny",
        "--n-envs",
        "1",
        "--seconds",
        "0.5",
        "--out",
    ]
    assert cli.main(args + [str(tmp_path / "loud")]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if "episode return" in ln]
    assert lines and all(" length 20 " in ln for ln in lines)  # 0.5 s episodes: 20 steps
    assert cli.main(args + [str(tmp_path / "quiet"), "--quiet"]) == 0
    assert "episode return" not in capsys.readouterr().out


def test_bc_on_a_dataset_of_another_id_is_refused_naming_both(tmp_path, monkeypatch, capsys):
    """An SRB id's dataset and its articulated twin have one observation and action shape:
    ``train bc Quadruped-v0 --dataset <a QuadrupedSRB-v0 dataset>`` trained and exited 0."""
    pytest.importorskip("minari")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))
    assert (
        cli.main(
            [
                "rollout",
                "QuadrupedSRB-v0",
                "--episodes",
                "1",
                "--seconds",
                "0.25",
                "--quiet",
                "--out",
                str(tmp_path / "r"),
                "--dataset",
                "so3loco/srb-v0",
            ]
        )
        == 0
    )
    capsys.readouterr()
    out = tmp_path / "bc"
    assert (
        cli.main(
            [
                "train",
                "bc",
                "Quadruped-v0",
                "--dataset",
                "so3loco/srb-v0",
                "--quiet",
                "--out",
                str(out),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "recorded on so3loco/QuadrupedSRB-v0, not so3loco/Quadruped-v0" in err
    assert not (out / "student.zip").exists()
    assert (
        cli.main(
            [
                "train",
                "bc",
                "QuadrupedSRB-v0",
                "--dataset",
                "so3loco/srb-v0",
                "--quiet",
                "--out",
                str(out),
            ]
        )
        == 0
    )


@pytest.mark.parametrize(
    "name", ["../../escape-v0", "/abs/path-v0", "no-version", "a/../b-v0", "t/a-v0"]
)
def test_record_dataset_refuses_a_name_that_is_no_dataset_id(tmp_path, monkeypatch, name):
    """The Python API checks the id first: nothing runs, no lock is written anywhere."""
    from so3loco.train import dataset

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "root" / "datasets"))
    ran = []
    monkeypatch.setattr(dataset, "run_episodes", lambda *a, **k: ran.append(1))
    with pytest.raises(ValueError, match="expected a dataset id like so3loco/trot-v0"):
        dataset.record_dataset(name, "QuadrupedSRB-v0")
    assert ran == [] and not any(tmp_path.rglob("*.lock"))


def test_dagger_warns_when_its_student_still_falls_at_the_end(capsys):
    """A budget too small to learn ends with a warning naming the falls, not in silence."""
    from so3loco.train.dagger import _warn_if_falling

    _warn_if_falling([{"round": 0, "rollout_falls": 3}], 4)  # the expert's own rollouts
    _warn_if_falling([{"round": 0, "rollout_falls": 0}, {"round": 1, "rollout_falls": 0}], 4)
    assert capsys.readouterr().err == ""
    _warn_if_falling([{"round": 0, "rollout_falls": 0}, {"round": 1, "rollout_falls": 3}], 4)
    err = capsys.readouterr().err
    assert "student of round 0 fell in 3 of the 4 episodes" in err and "--rounds" in err
