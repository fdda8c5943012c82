"""Episodes on Ray: the same metrics as here, and a killed worker loses nothing.

Each test starts its own local Ray runtime (through ``--ray local``, two CPUs, no dashboard)
in a child process, so nothing needs to be running before ``make test``.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("ray")

SO3LOCO = [sys.executable, "-m", "so3loco.train.cli"]
TASK = ["rollout", "QuadrupedSRB-v0", "--speed", "1.0", "--push", "80", "--quiet"]
TIMING = {"env_steps_per_s"}
MPC_TIMING = {"solve_ms_p50", "solve_ms_p90", "solve_ms_p99", "solve_ms_max"}


def _run(args, **kw):
    return subprocess.run(SO3LOCO + args, capture_output=True, text=True, timeout=600, **kw)


@pytest.mark.forks
def test_the_same_seeds_give_the_same_metrics_with_and_without_ray(tmp_path):
    args = TASK + ["--episodes", "3", "--seconds", "0.5", "--seed", "5"]
    here = _run(args + ["--out", str(tmp_path / "here")])
    on_ray = _run(args + ["--out", str(tmp_path / "ray"), "--ray", "local"])
    assert here.returncode == 0, here.stderr
    assert on_ray.returncode == 0, on_ray.stderr
    a = json.loads((tmp_path / "here" / "metrics.json").read_text())
    b = json.loads((tmp_path / "ray" / "metrics.json").read_text())
    assert a["seeds"] == b["seeds"] == [5, 6, 7]
    assert {k: v for k, v in a.items() if k not in TIMING | {"mpc"}} == {
        k: v for k, v in b.items() if k not in TIMING | {"mpc"}
    }
    assert {k: v for k, v in a["mpc"].items() if k not in MPC_TIMING} == {
        k: v for k, v in b["mpc"].items() if k not in MPC_TIMING
    }


def _descendants(root: int) -> list[int]:
    """Every process below ``root`` in the process tree (from /proc): this test's own Ray
    runtime, so a Ray job of someone else on the machine is never touched."""
    parent = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    stat = f.read()
            except OSError:
                continue
            parent[int(entry)] = int(stat[stat.rindex(")") + 2 :].split()[1])
    found, frontier = [], [root]
    while frontier:
        kids = [pid for pid, ppid in parent.items() if ppid in frontier]
        found += kids
        frontier = kids
    return found


def _ray_task_pids(root: int) -> list[int]:
    """The Ray workers running an episode (``ray::run_seed``) started under ``root``."""
    pids = []
    for pid in _descendants(root):
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                if f.read().startswith(b"ray::run_seed"):
                    pids.append(pid)
        except OSError:
            continue
    return pids


def _long_dataset_rollout(tmp_path, name):
    """A ``--ray local --dataset`` rollout of six 20 s episodes (about 2 s of work each, long
    enough to be killed in the middle), started in the background."""
    env = dict(os.environ, MINARI_DATASETS_PATH=str(tmp_path / "ds"))
    args = TASK + ["--episodes", "6", "--seconds", "20", "--seed", "0", "--ray", "local"]
    args += ["--out", str(tmp_path / "r"), "--dataset", name]
    proc = subprocess.Popen(
        SO3LOCO + args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    return proc, env


@pytest.mark.forks
def test_a_worker_killed_mid_episode_is_retried_and_the_dataset_is_whole(tmp_path, monkeypatch):
    minari = pytest.importorskip("minari")
    proc, env = _long_dataset_rollout(tmp_path, "so3loco/ray-v0")
    killed = None
    while killed is None:
        assert proc.poll() is None, (
            f"the run ended before a worker could be killed: {proc.stderr.read()}"
        )
        pids = _ray_task_pids(proc.pid)
        if pids:
            time.sleep(0.3)  # into an episode
            pids = _ray_task_pids(proc.pid)
            if pids:
                killed = pids[0]
                os.kill(killed, signal.SIGKILL)
        time.sleep(0.05)
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert metrics["episodes"] == 6 and metrics["seeds"] == [0, 1, 2, 3, 4, 5]
    monkeypatch.setenv("MINARI_DATASETS_PATH", env["MINARI_DATASETS_PATH"])
    ds = minari.load_dataset("so3loco/ray-v0")
    episodes = list(ds.iterate_episodes())
    assert [ep.id for ep in episodes] == [0, 1, 2, 3, 4, 5]
    assert ds.total_steps == metrics["env_steps"]
    starts = [ep.observations[0].tobytes() for ep in episodes]
    assert len(set(starts)) == 6  # six different seeded episodes, none twice


def _student_params(path):
    import torch

    from so3loco.train.run_files import load_student_file

    policy = load_student_file(path)
    return torch.cat([p.detach().flatten() for p in policy.parameters()])


@pytest.mark.forks
def test_dagger_labels_on_ray_train_the_same_student_and_eval_gives_the_same_metrics(tmp_path):
    import torch

    dagger = ["train", "dagger", "QuadrupedSRB-v0", "--rounds", "2", "--episodes", "2"]
    dagger += ["--seconds", "0.4", "--epochs", "2", "--push", "0", "--quiet"]
    here = _run(dagger + ["--out", str(tmp_path / "here")])
    on_ray = _run(dagger + ["--out", str(tmp_path / "ray"), "--ray", "local"])
    assert here.returncode == 0, here.stderr
    assert on_ray.returncode == 0, on_ray.stderr
    a = json.loads((tmp_path / "here" / "train.json").read_text())["history"]
    b = json.loads((tmp_path / "ray" / "train.json").read_text())["history"]
    strip = [{k: v for k, v in h.items() if k != "wall_s"} for h in a]
    assert strip == [{k: v for k, v in h.items() if k != "wall_s"} for h in b]
    student = tmp_path / "here" / "student.zip"
    assert torch.equal(_student_params(student), _student_params(tmp_path / "ray" / "student.zip"))
    # the student evaluated here and on Ray: the same episodes
    ev = ["eval", str(student), "QuadrupedSRB-v0", "--episodes", "2", "--seconds", "0.4"]
    ev += ["--speed", "1.0", "--quiet"]
    e_here = _run(ev + ["--json", str(tmp_path / "e_here.json")])
    e_ray = _run(ev + ["--json", str(tmp_path / "e_ray.json"), "--ray", "local"])
    assert e_here.returncode == 0, e_here.stderr
    assert e_ray.returncode == 0, e_ray.stderr
    x = json.loads((tmp_path / "e_here.json").read_text())
    y = json.loads((tmp_path / "e_ray.json").read_text())
    for side in ("policy", "expert"):
        for key in ("mean_return", "falls", "rmse_velocity", "rmse_orientation", "env_steps"):
            assert x[side][key] == y[side][key], (side, key)
    assert x["seeds"] == y["seeds"]


@pytest.mark.forks
def test_a_driver_killed_mid_run_leaves_nothing_that_loads_as_complete(tmp_path, monkeypatch):
    minari = pytest.importorskip("minari")
    proc, env = _long_dataset_rollout(tmp_path, "so3loco/cut-v0")
    while not _ray_task_pids(proc.pid):  # episodes under way: the driver is mid-run
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.05)
    time.sleep(0.5)
    runtime = _descendants(proc.pid)  # the Ray runtime this driver started, orphaned below
    proc.kill()
    proc.wait(timeout=60)
    for pid in runtime:  # (not `ray stop`: that would stop every Ray job on the machine)
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert not (tmp_path / "r" / "metrics.json").exists()
    monkeypatch.setenv("MINARI_DATASETS_PATH", env["MINARI_DATASETS_PATH"])
    assert "so3loco/cut-v0" not in minari.list_local_datasets()
    with pytest.raises(FileNotFoundError, match="not found locally"):
        minari.load_dataset("so3loco/cut-v0")
    # the same command runs again from scratch: no lock or half-written result is in its way
    again = TASK + ["--episodes", "1", "--seconds", "0.2", "--seed", "0"]
    again += ["--out", str(tmp_path / "r"), "--dataset", "so3loco/cut-v0"]
    rerun = _run(again, env=env)
    assert rerun.returncode == 0, rerun.stderr
    assert (tmp_path / "r" / "metrics.json").exists()


@pytest.mark.forks
def test_a_sweep_runs_its_grid_on_tune_and_a_trial_repeats_here(tmp_path):
    pytest.importorskip("ray.tune")
    from so3loco.train.sweep import run_trial

    out = tmp_path / "sweep"
    args = ["sweep", "QuadrupedSRB-v0", "--residual-scales", "0.1,0.3", "--timesteps", "256"]
    args += ["--seconds", "0.5", "--eval-episodes", "2", "--out", str(out), "--quiet"]
    done = _run(args + ["--ray", "local"])
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "sweep.json").read_text())
    names = [t["name"] for t in summary["trials"]]
    assert names == ["ppo_scale0.1_nominal_seed0", "ppo_scale0.3_nominal_seed0"]
    table = (out / "sweep.md").read_text()
    assert all(f"| {name} |" in table for name in names)
    first = summary["trials"][0]
    assert json.loads((Path(first["out"]) / "eval.json").read_text())["env_kwargs"] == {
        "residual_scale": 0.1
    }
    # the same trial run here, into another folder: the same training and evaluation
    again = run_trial({**first, "out": str(tmp_path / "again")})
    for key in ("return_fraction", "falls", "expert_falls", "rmse_velocity", "timesteps"):
        assert again[key] == first[key], key
    # a second sweep into the same folder needs --overwrite
    refused = _run(args + ["--ray", "local"])
    assert refused.returncode == 2 and "--overwrite" in refused.stderr


def test_an_unreachable_ray_address_is_one_line_naming_it(monkeypatch, capsys):
    """``rollout --ray 10.255.255.1:1`` was a 66-line ConnectionError."""
    ray = pytest.importorskip("ray")
    from so3loco.train import cli

    def unreachable(*args, **kwargs):
        raise ConnectionError("Could not find any running Ray instance.\n  (60 more lines)")

    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    monkeypatch.setattr(ray, "init", unreachable)
    assert (
        cli.main(
            [
                "rollout",
                "QuadrupedSRB-v0",
                "--seconds",
                "0.25",
                "--quiet",
                "--ray",
                "10.255.255.1:1",
                "--out",
                "/tmp/so3loco-never-written",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--ray 10.255.255.1:1: no Ray cluster answered there" in err[0]
