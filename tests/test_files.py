"""The fault campaign on what the project writes and reads (issue: nothing lost, nothing cryptic).

Each case ends in a clear error or a complete result, and nothing half-written carries a final
name: kill -9 a rollout, a DAgger and a residual run mid-run, a full disk (a file-size limit
on a child process: the kernel's EFBIG, as a full disk gives ENOSPC), two writers at once,
every saved file truncated, a foreign or mixed-up file.
"""

import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from so3loco.train import cli
from so3loco.train.io import FileProblem, atomic_folder, read_json
from so3loco.train.rundir import claim, claim_name

SO3LOCO = [sys.executable, "-m", "so3loco.train.cli"]
TINY_ROLLOUT = ["rollout", "QuadrupedSRB-v0", "--seconds", "0.25", "--quiet"]


def _final_names(folder: Path) -> set[str]:
    """Every entry under ``folder`` whose name is not hidden (what a reader would trust)."""
    return {
        str(p.relative_to(folder))
        for p in folder.rglob("*")
        if not any(part.startswith(".") for part in p.relative_to(folder).parts)
    }


def _hidden(folder: Path) -> set[str]:
    return {
        p.name for p in folder.rglob(".*") if p.name != ".so3loco.lock" and "lock" not in p.name
    }


def _run_limited(args: list[str], limit_bytes: int, env=None) -> subprocess.CompletedProcess:
    """Run the CLI in a child whose files cannot grow past ``limit_bytes`` (a full disk)."""

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write fails with EFBIG instead

    return subprocess.run(
        SO3LOCO + args, preexec_fn=limit, capture_output=True, text=True, env=env, timeout=300
    )


def _kill_when(proc: subprocess.Popen, ready) -> None:
    """SIGKILL ``proc`` as soon as ``ready()`` is true (fails if it ends first). It waits on
    the event, however slow the machine: no wall-clock budget."""
    while not ready():
        assert proc.poll() is None, f"the run ended before it could be killed: {proc.stderr.read()}"
        time.sleep(0.02)
    proc.kill()
    proc.wait()


# -- output folders: one writer, no silent replacement --------------------------------------
def test_a_second_writer_of_an_output_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "r"
    with claim(out, ("metrics.json",)):
        assert cli.main(TINY_ROLLOUT + ["--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "in use by another so3loco process" in err and f"pid {os.getpid()}" in err
    assert not (out / "metrics.json").exists()
    assert cli.main(TINY_ROLLOUT + ["--out", str(out)]) == 0  # released: the next one runs


def test_two_rollouts_into_one_folder_at_once_one_is_refused(tmp_path):
    out = tmp_path / "r"
    cmd = SO3LOCO + ["rollout", "QuadrupedSRB-v0", "--episodes", "40", "--quiet"]
    first = subprocess.Popen(
        cmd + ["--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        while not (out / ".so3loco.lock").exists() or not (out / ".so3loco.lock").read_text():
            assert first.poll() is None, first.stderr.read()
            time.sleep(0.02)
        second = subprocess.run(
            cmd[:-3] + ["--seconds", "0.25", "--out", str(out)],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert first.poll() is None  # the first still runs: it was refused for the lock
    finally:
        first.kill()
        first.wait()
    assert second.returncode == 2 and "in use by another so3loco process" in second.stderr
    assert f"pid {first.pid}" in second.stderr
    assert not (out / "metrics.json").exists()


def test_existing_results_need_overwrite_which_replaces_all_of_them(tmp_path, capsys):
    out = tmp_path / "r"
    assert cli.main(TINY_ROLLOUT + ["--out", str(out), "--video"]) == 0
    before = (out / "metrics.json").read_text()
    assert cli.main(TINY_ROLLOUT + ["--out", str(out), "--seed", "3"]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert (out / "metrics.json").read_text() == before and (out / "rollout.gif").exists()
    assert cli.main(TINY_ROLLOUT + ["--out", str(out), "--seed", "3", "--overwrite"]) == 0
    assert json.loads((out / "metrics.json").read_text())["seeds"] == [3]
    assert not (out / "rollout.gif").exists()  # the old run's video does not stay beside it


def test_a_killed_rollout_leaves_no_results_and_no_lock(tmp_path):
    out = tmp_path / "r"
    cmd = SO3LOCO + ["rollout", "QuadrupedSRB-v0", "--episodes", "50", "--quiet", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _kill_when(
        proc, lambda: (out / ".so3loco.lock").exists() and (out / ".so3loco.lock").stat().st_size
    )
    assert _final_names(out) == set()
    # what a kill during a write leaves (a temporary file, a staging folder) goes at the next claim
    (out / ".metrics.json.tmp-abc.json").write_text("{")
    (out / ".rollout.gif.staging-abc").mkdir()
    assert cli.main(TINY_ROLLOUT + ["--out", str(out)]) == 0
    assert _final_names(out) == {"metrics.json"} and _hidden(out) == set()


def test_atomic_folder_leaves_nothing_when_filling_it_fails(tmp_path):
    with pytest.raises(RuntimeError), atomic_folder(tmp_path / "ckpt") as tmp:
        (tmp / "model.zip").write_bytes(b"half")
        raise RuntimeError("killed")
    assert list(tmp_path.iterdir()) == []


# -- a full disk ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "args",
    [
        TINY_ROLLOUT + ["--video"],
        ["train", "residual", "QuadrupedSRB-v0", "--tiny", "--quiet", "--n-envs", "1"],
        ["train", "dagger", "QuadrupedSRB-v0", "--tiny", "--quiet"],
    ],
    ids=["rollout-video", "residual", "dagger"],
)
def test_a_full_disk_is_a_clear_error_and_leaves_nothing_final(tmp_path, args):
    out = tmp_path / "out"
    r = _run_limited(args + ["--out", str(out)], limit_bytes=20_000)
    assert r.returncode == 2, r.stderr
    assert "so3loco: error: no space left" in r.stderr and "Traceback" not in r.stderr
    finals = _final_names(out)
    for name in ("metrics.json", "rollout.gif", "model.zip", "student.zip", "train.json"):
        assert name not in finals
    assert not [n for n in finals if n.startswith("checkpoints/") or n.startswith("rounds/")]


def test_a_full_disk_while_writing_a_dataset_leaves_no_dataset(tmp_path):
    pytest.importorskip("minari")
    env = dict(os.environ, MINARI_DATASETS_PATH=str(tmp_path / "ds"))
    args = TINY_ROLLOUT + ["--out", str(tmp_path / "r"), "--dataset", "so3loco/full-v0"]
    r = _run_limited(args, limit_bytes=20_000, env=env)
    assert r.returncode == 2 and "no space left" in r.stderr and "Traceback" not in r.stderr
    assert _final_names(tmp_path / "ds") == set()  # not even the namespace folder it made
    assert not (tmp_path / "r" / "metrics.json").exists()


# -- datasets -------------------------------------------------------------------------------
def test_a_dataset_name_has_one_writer_and_is_replaced_only_with_overwrite(
    tmp_path, monkeypatch, capsys
):
    minari = pytest.importorskip("minari")

    root = tmp_path / "ds"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    args = TINY_ROLLOUT + ["--dataset", "so3loco/one-v0"]
    with claim_name(root, "so3loco/one-v0", "Minari dataset 'so3loco/one-v0'"):
        assert cli.main(args + ["--out", str(tmp_path / "a")]) == 2
        assert "in use by another so3loco process" in capsys.readouterr().err
    # a killed writer's staging folder is removed by the next writer of that name
    (root / "so3loco" / ".one-v0.staging-dead").mkdir(parents=True)

    def fail(**kwargs):
        raise OSError(28, "No space left on device", "/fake")

    monkeypatch.setattr(minari, "create_dataset_from_buffers", fail)
    assert cli.main(args + ["--out", str(tmp_path / "a")]) == 2
    assert "no space left" in capsys.readouterr().err
    assert sorted(p.name for p in (root / "so3loco").iterdir()) == [".one-v0.lock"]
    monkeypatch.undo()
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    assert cli.main(args + ["--out", str(tmp_path / "a"), "--overwrite"]) == 0
    assert cli.main(args + ["--out", str(tmp_path / "b")]) == 2
    assert "already exists" in capsys.readouterr().err
    args3 = args + ["--out", str(tmp_path / "b"), "--overwrite", "--episodes", "3"]
    assert cli.main(args3) == 0
    assert minari.load_dataset("so3loco/one-v0").total_episodes == 3
    assert sorted(p.name for p in (root / "so3loco").iterdir()) == [".one-v0.lock", "one-v0"]


def test_a_refused_dataset_command_leaves_nothing_in_the_data_root(tmp_path, monkeypatch, capsys):
    """Refused after its name was claimed (a command out of range), the dataset command
    removes the lock and the namespace folder it made."""
    root = tmp_path / "ds"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    args = TINY_ROLLOUT + ["--dataset", "fresh/one-v0", "--out", str(tmp_path / "a")]
    assert cli.main(args + ["--speed", "99"]) == 2
    assert "outside the quadruped's range" in capsys.readouterr().err
    assert list(root.rglob("*")) == []


def test_rollout_dataset_runs_the_episodes_once_and_its_metrics_match_a_plain_rollout(
    tmp_path, monkeypatch
):
    pytest.importorskip("minari")
    from so3loco.envs.legged_env import LeggedEnv

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "ds"))
    steps = []
    real_step = LeggedEnv.step

    def counting_step(self, action):
        steps.append(1)
        return real_step(self, action)

    monkeypatch.setattr(LeggedEnv, "step", counting_step)
    base = ["rollout", "QuadrupedSRB-v0", "--speed", "1.0", "--episodes", "2", "--seconds", "0.5"]
    base += ["--push", "80", "--quiet"]
    assert cli.main(base + ["--out", str(tmp_path / "d"), "--dataset", "so3loco/m-v0"]) == 0
    assert len(steps) == 2 * 20  # one pass: the dataset's episodes are the metrics' episodes
    assert cli.main(base + ["--out", str(tmp_path / "p")]) == 0
    with_dataset = read_json(tmp_path / "d" / "metrics.json", "metrics")
    plain = read_json(tmp_path / "p" / "metrics.json", "metrics")
    assert with_dataset["env_steps"] == plain["env_steps"] == 40
    assert with_dataset["mpc"]["solves"] == plain["mpc"]["solves"] == 40
    for key in ("mean_return", "rmse_velocity", "rmse_orientation", "rmse_position", "mean_speed"):
        # the dataset acts in "grf" mode with the label: the same forces up to rounding
        np.testing.assert_allclose(with_dataset[key], plain[key], rtol=1e-6, err_msg=key)


# -- training runs: resume after kill -9 ------------------------------------------------------
DAGGER = ["train", "dagger", "QuadrupedSRB-v0", "--rounds", "5", "--episodes", "2"]
DAGGER += ["--seconds", "1", "--epochs", "3", "--net-arch", "16,16", "--quiet"]


def test_a_killed_dagger_run_resumes_to_the_same_student_bit_for_bit(tmp_path):
    torch = pytest.importorskip("torch")
    from so3loco.policies.student import load_student

    killed = tmp_path / "killed"
    proc = subprocess.Popen(
        SO3LOCO + DAGGER + ["--out", str(killed)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _kill_when(proc, lambda: (killed / "rounds" / "round_000").is_dir())
    done = sorted(p.name for p in (killed / "rounds").glob("round_*"))
    assert 1 <= len(done) < 5 and not (killed / "student.zip").exists()
    assert not (killed / "train.json").exists()
    assert cli.main(DAGGER + ["--out", str(killed)]) == 2  # neither resumed nor overwritten
    assert cli.main(DAGGER + ["--out", str(killed), "--resume"]) == 0
    whole = tmp_path / "whole"
    assert cli.main(DAGGER + ["--out", str(whole)]) == 0
    a = load_student(killed / "student.zip").state_dict()
    b = load_student(whole / "student.zip").state_dict()
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    history = read_json(killed / "train.json", "train.json")["history"]
    assert [h["round"] for h in history] == [0, 1, 2, 3, 4]
    # more rounds on a finished run, and settings that differ, are told apart
    assert cli.main(DAGGER + ["--out", str(killed), "--resume"]) == 2
    assert cli.main(DAGGER[:-1] + ["--speed", "1.0", "--out", str(killed), "--resume"]) == 2


def test_a_killed_residual_run_resumes_from_its_newest_checkpoint(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "ppo"
    args = ["train", "residual", "QuadrupedSRB-v0", "--n-envs", "1", "--seconds", "0.5"]
    args += ["--timesteps", "3072", "--checkpoint-every", "512", "--quiet", "--out", str(out)]
    proc = subprocess.Popen(
        SO3LOCO + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    _kill_when(proc, lambda: any((out / "checkpoints").glob("step_*")))
    for name in ("model.zip", "vecnormalize.pkl", "train.json"):
        assert not (out / name).exists()
    newest = sorted((out / "checkpoints").glob("step_*"))[-1]
    assert {p.name for p in newest.iterdir()} == {"model.zip", "vecnormalize.pkl"}
    assert cli.main(args + ["--resume"]) == 0
    meta = read_json(out / "train.json", "train.json")
    assert meta["resumed_from"] == newest.name and meta["timesteps"] >= 3072
    assert int(newest.name.split("_")[1]) >= 512
    assert cli.main(args[:-2] + ["--timesteps", "3072", "--out", str(out), "--resume"]) == 2
    assert "trained" in capsys.readouterr().err


# -- reading: missing, truncated, foreign, mixed-up files ------------------------------------
@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    pytest.importorskip("stable_baselines3")
    root = tmp_path_factory.mktemp("runs")
    for algo in ("dagger", "residual"):
        args = ["train", algo, "QuadrupedSRB-v0", "--tiny", "--quiet", "--out", str(root / algo)]
        assert cli.main(args + (["--n-envs", "1"] if algo == "residual" else [])) == 0
    return root


def _eval(policy: Path) -> list[str]:
    return ["eval", str(policy), "QuadrupedSRB-v0", "--episodes", "1", "--seconds", "0.25"]


@pytest.mark.parametrize(
    "run, name",
    [
        ("dagger", "student.zip"),
        ("dagger", "train.json"),
        ("residual", "model.zip"),
        ("residual", "vecnormalize.pkl"),
        ("residual", "train.json"),
    ],
)
@pytest.mark.parametrize("damage", ["truncated", "missing", "foreign"])
def test_a_damaged_saved_file_is_named_in_a_one_line_error(
    runs, tmp_path, capsys, run, name, damage
):
    folder = tmp_path / run
    shutil.copytree(runs / run, folder)
    path = folder / name
    if damage == "truncated":
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif damage == "missing":
        path.unlink()
    else:
        path.write_bytes(b"\x00just some bytes\n" * 64)
    policy = folder / "student.zip" if run == "dagger" else folder
    code = cli.main(_eval(policy) + ["--quiet"])
    err = capsys.readouterr().err
    if (run, name, damage) == ("dagger", "train.json", "missing"):
        assert code == 0, err  # a student file alone is a whole policy
        return
    assert code == 2, err
    assert err.startswith("so3loco: error: ") and err.count("\n") == 1
    assert str(path) in err or (name == "student.zip" and str(policy) in err)


def test_a_plain_sb3_model_and_files_of_two_runs_are_told_apart(runs, tmp_path, capsys):
    from stable_baselines3 import PPO

    lone = tmp_path / "lone"
    lone.mkdir()
    PPO.load(str(runs / "residual" / "model.zip"), device="cpu").save(str(lone / "ppo.zip"))
    assert cli.main(_eval(lone / "ppo.zip") + ["--quiet"]) == 2
    assert "stable-baselines3 algorithm" in capsys.readouterr().err
    # the model.zip of a run is taken as its folder
    assert cli.main(_eval(runs / "residual" / "model.zip") + ["--quiet"]) == 0
    capsys.readouterr()
    mixed = tmp_path / "mixed"
    shutil.copytree(runs / "residual", mixed)
    shutil.copy(lone / "ppo.zip", mixed / "model.zip")  # another save of the model: other bytes
    assert cli.main(_eval(mixed) + ["--quiet"]) == 2
    assert "not the file its train.json recorded" in capsys.readouterr().err
    assert cli.main(_eval(tmp_path / "nothing.zip") + ["--quiet"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_readers_raise_file_problems_not_library_errors(tmp_path):
    from so3loco.train.run_files import load_normalization, zip_kind

    (tmp_path / "a.json").write_text('{"config": ')
    with pytest.raises(FileProblem, match="not valid JSON"):
        read_json(tmp_path / "a.json", "x")
    (tmp_path / "b.json").write_text("[1, 2]")
    with pytest.raises(FileProblem, match="not a JSON object"):
        read_json(tmp_path / "b.json", "x")
    with pytest.raises(FileProblem, match="lacks config"):
        read_json(_write(tmp_path / "c.json", "{}"), "x", ("config",))
    with pytest.raises(FileProblem, match="not a zip file"):
        zip_kind(_write(tmp_path / "d.zip", "PK"))
    import pickle

    (tmp_path / "e.pkl").write_bytes(pickle.dumps({"not": "a VecNormalize"}))
    with pytest.raises(FileProblem, match="not SB3's VecNormalize"):
        load_normalization(tmp_path / "e.pkl", (10,))


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_resume_skips_damaged_checkpoints_orders_by_step_and_keeps_the_total(tmp_path, capsys):
    """A run stopped at any checkpoint and resumed takes the steps of one never stopped; a
    damaged newest checkpoint (garbage, empty, truncated files, an empty folder) is named
    and the newest intact one used; a folder that is no ``step_N`` is not a checkpoint."""
    pytest.importorskip("stable_baselines3")
    from so3loco.train.checkpoints import latest_checkpoint

    args = [
        "train",
        "residual",
        "QuadrupedSRB-v0",
        "--n-envs",
        "1",
        "--seconds",
        "0.5",
        "--timesteps",
        "1024",
        "--ppo-rollout",
        "256",
        "--checkpoint-every",
        "256",
        "--quiet",
    ]
    whole = tmp_path / "whole"
    assert cli.main(args + ["--out", str(whole)]) == 0
    total = read_json(whole / "train.json", "train.json")["timesteps"]
    steps = sorted(p.name for p in (whole / "checkpoints").glob("step_*"))
    assert steps[:2] == ["step_000000256", "step_000000512"]  # taken at rollout starts
    damages = {
        "garbage normalisation": lambda c: (c / "vecnormalize.pkl").write_bytes(b"not a pickle"),
        "empty normalisation": lambda c: (c / "vecnormalize.pkl").write_bytes(b""),
        "truncated model": lambda c: (c / "model.zip").write_bytes(
            (c / "model.zip").read_bytes()[:100]
        ),
        "empty folder": lambda c: [p.unlink() for p in c.iterdir()],
    }
    for what, damage in damages.items():
        run = tmp_path / what.replace(" ", "_")
        shutil.copytree(whole, run)
        for name in ("model.zip", "vecnormalize.pkl", "train.json"):
            (run / name).unlink()  # stopped: no results yet
        ckpts = run / "checkpoints"
        for later in ckpts.glob("step_*"):
            if later.name > "step_000000768":
                shutil.rmtree(later)
        damage(ckpts / "step_000000768")
        (ckpts / "step_backup").mkdir()  # sorts after step_0… by name: not a checkpoint
        assert latest_checkpoint(ckpts).name == "step_000000768"
        capsys.readouterr()
        assert cli.main(args + ["--out", str(run), "--resume"]) == 0, what
        err = capsys.readouterr().err
        assert "step_000000768 is damaged" in err and str(ckpts / "step_000000768") in err, what
        assert "resuming from step_000000512" in err, what
        meta = read_json(run / "train.json", "train.json")
        assert meta["resumed_from"] == "step_000000512" and meta["timesteps"] == total, what


@pytest.mark.parametrize("files", ["a list", "missing", "empty"])
def test_a_train_json_without_its_files_hashes_is_refused_not_trusted(
    runs, tmp_path, capsys, files
):
    folder = tmp_path / "residual"
    shutil.copytree(runs / "residual", folder)
    meta = json.loads((folder / "train.json").read_text())
    if files == "a list":
        meta["files"] = list(meta["files"])
    elif files == "missing":
        del meta["files"]
    else:
        meta["files"] = {}
    (folder / "train.json").write_text(json.dumps(meta))
    assert cli.main(_eval(folder) + ["--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no table of its files' hashes" in err and str(folder / "train.json") in err


def test_a_refused_command_leaves_no_lock_folder_or_run_json(tmp_path, capsys):
    for argv, out in (
        (["rollout", "QuadrupedSRB-v0", "--speed", "5"], tmp_path / "new" / "deeper"),
        (
            ["train", "residual", "QuadrupedSRB-v0", "--speed", "5", "--tiny", "--quiet"],
            tmp_path / "run",
        ),
    ):
        assert cli.main(argv + ["--out", str(out)]) == 2
        assert "outside the quadruped's range" in capsys.readouterr().err
        assert not out.exists() and not (tmp_path / "new").exists()
    # a folder that was there keeps what it had, and loses the lock this command made
    kept = tmp_path / "kept"
    kept.mkdir()
    (kept / "notes.txt").write_text("mine")
    assert cli.main(["rollout", "QuadrupedSRB-v0", "--speed", "5", "--out", str(kept)]) == 2
    assert sorted(p.name for p in kept.iterdir()) == ["notes.txt"]


def test_dagger_and_bc_train_on_the_env_their_flags_make(tmp_path):
    """--terrain, --obs-blocks and the randomization flags reach the student's env and its
    labelling episodes (they were dropped once, and the student learned the flat floor)."""
    pytest.importorskip("torch")
    from so3loco.policies.student import load_student

    out = tmp_path / "stairs"
    args = [
        "train",
        "dagger",
        "QuadrupedSRB-v0",
        "--tiny",
        "--quiet",
        "--out",
        str(out),
        "--terrain",
        "stairs",
        "--terrain-level",
        "4",
        "--obs-blocks",
        "height_scan",
        "--mass-scale",
        "1.2",
    ]
    assert cli.main(args) == 0
    config = read_json(out / "train.json", "train.json")["config"]
    assert dict((k, v) for k, v in config["env_kwargs"]) == {
        "terrain": "stairs",
        "terrain_level": 4,
        "terrain_aware": True,
        "obs_blocks": ["height_scan"],
        "mass_scale": [1.2, 1.2],
    }
    import gymnasium as gym

    scan = gym.make("so3loco/QuadrupedSRB-v0", obs_blocks=("height_scan",))
    student = load_student(out / "student.zip")
    assert student.observation_space.shape == scan.observation_space.shape
    first = np.load(next((out / "rounds").glob("round_000/*.npz")))
    assert first[first.files[0]].shape[1] == scan.observation_space.shape[0]


def test_a_damaged_checkpoint_of_the_same_step_is_written_anew(tmp_path):
    """A resume that fell back past a damaged checkpoint writes that step again; it used to
    keep the damaged folder (``save_checkpoint`` returned when the step's folder existed)."""
    from so3loco.train.checkpoints import save_checkpoint

    class Saves:
        num_timesteps = 512

        def __init__(self, text):
            self.text = text

        def save(self, path):
            Path(path).write_text(self.text)

    folder = tmp_path / "checkpoints"
    first = save_checkpoint(folder, Saves("model 1"), Saves("norm 1"))
    (first / "model.zip").write_bytes(b"\x00damaged")
    (first / "vecnormalize.pkl").unlink()
    again = save_checkpoint(folder, Saves("model 2"), Saves("norm 2"))
    assert again == first and sorted(p.name for p in folder.iterdir()) == [first.name]
    assert (again / "model.zip").read_text() == "model 2"
    assert (again / "vecnormalize.pkl").read_text() == "norm 2"


def test_eval_takes_a_dagger_run_folder_as_its_student(runs, capsys):
    """``eval runs/dagger`` said the folder's train.json was "not written by this so3loco
    command"; the folder of a bc|dagger run stands for its ``student.zip``."""
    by_file = cli.main(_eval(runs / "dagger" / "student.zip"))
    file_out = capsys.readouterr().out
    assert by_file == 0
    assert cli.main(_eval(runs / "dagger")) == 0
    folder_out = capsys.readouterr().out
    rows = [line.split()[:3] for line in file_out.splitlines() if line.startswith("return")]
    assert rows and rows == [
        line.split()[:3] for line in folder_out.splitlines() if line.startswith("return")
    ]


@pytest.mark.parametrize(
    "field, value, said",
    [
        ("gait", 7, "config.gait is 7, not a string"),
        ("env_kwargs", "junk", "config.env_kwargs must be a list of [name, value] pairs"),
        ("speed", "fast", "config.speed is 'fast', not a number"),
    ],
)
def test_an_edited_train_json_task_is_one_line_naming_the_field(
    runs, tmp_path, capsys, field, value, said
):
    folder = tmp_path / "dagger"
    shutil.copytree(runs / "dagger", folder)
    meta = json.loads((folder / "train.json").read_text())
    meta["config"][field] = value
    (folder / "train.json").write_text(json.dumps(meta))
    assert cli.main(["eval", str(folder / "student.zip"), "--episodes", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and said in err[0] and "train.json" in err[0]


def test_eval_of_a_residual_run_counts_the_nmpc_its_env_solves(runs, capsys, tmp_path):
    """A residual policy acts on top of the NMPC solved inside ``env.step``: its cost per
    action is both, so it cannot look faster than the NMPC alone (it printed a 'speed-up')."""
    out = tmp_path / "eval.json"
    assert cli.main(_eval(runs / "residual") + ["--quiet", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    r = json.loads(out.read_text())
    p = r["policy"]
    assert p["ms_nmpc_in_step"] > 0.0 and p["ms_per_action"] > p["ms_policy"]
    assert p["ms_per_action"] == pytest.approx(p["ms_policy"] + p["ms_nmpc_in_step"])
    assert r["speedup_per_action"] < 1.0
    assert "the NMPC solved in env.step" in printed and "speed-up" not in printed
