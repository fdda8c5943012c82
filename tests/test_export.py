"""``so3loco export``: a trained run as ONNX, run by onnxruntime with neither torch nor
stable-baselines3 importable, acting as the policy it came from."""

import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("onnxruntime")
pytest.importorskip("stable_baselines3")

from so3loco.policies.deployed import ONNX_FILE, SPEC_FILE, DeployedPolicy  # noqa: E402
from so3loco.train import cli  # noqa: E402

TINY = ["QuadrupedSRB-v0", "--tiny", "--quiet"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A tiny DAgger run and a tiny residual PPO run, each exported."""
    root = tmp_path_factory.mktemp("runs")
    assert cli.main(["train", "dagger", *TINY, "--out", str(root / "dagger")]) == 0
    assert cli.main(["train", "residual", *TINY, "--n-envs", "1", "--out", str(root / "ppo")]) == 0
    for name in ("dagger", "ppo"):
        assert cli.main(["export", str(root / name), "--out", str(root / f"{name}_onnx")]) == 0
    return root


def _recorded_observations(mode: str, n: int = 1000) -> np.ndarray:
    """``n`` observations of the expert walking (a push now and then), in ``mode``."""
    env = gym.make("so3loco/QuadrupedSRB-v0", action_mode=mode, push_force=(0.0, 60.0))
    zero = np.zeros(env.action_space.shape)
    obs, _ = env.reset(seed=3)
    seen = []
    while len(seen) < n:
        seen.append(obs)
        obs, _, term, trunc, _ = env.step(env.unwrapped.expert_action() if mode == "grf" else zero)
        if term or trunc:
            obs, _ = env.reset(seed=len(seen))
    env.close()
    return np.asarray(seen, dtype=np.float32)


def test_an_exported_student_acts_as_its_policy_on_a_thousand_recorded_observations(runs):
    from so3loco.policies.student import load_student

    student = load_student(runs / "dagger" / "student.zip")
    obs = _recorded_observations("grf")
    expected, _ = student.predict(obs, deterministic=True)
    exported = DeployedPolicy(runs / "dagger_onnx")
    np.testing.assert_allclose(exported.act(obs), expected, atol=1e-5, rtol=0)
    np.testing.assert_allclose(exported.act(obs[7]), expected[7], atol=1e-5, rtol=0)
    spec = exported.spec
    assert spec["kind"] == "student" and spec["action"]["mode"] == "grf"
    assert spec["env_id"] == "so3loco/QuadrupedSRB-v0" and spec["normalization"] is None
    layout = spec["observation"]["layout"]
    assert max(stop for _, stop in layout.values()) == spec["observation"]["size"] == obs.shape[1]


def test_an_exported_residual_folds_its_normalisation_in_and_acts_as_ppo(runs):
    from stable_baselines3 import PPO

    from so3loco.train.run_files import load_normalization

    model = PPO.load(str(runs / "ppo" / "model.zip"), device="cpu")
    obs = _recorded_observations("residual")
    norm = load_normalization(runs / "ppo" / "vecnormalize.pkl", obs.shape[1:])
    normed = np.clip(
        (obs - norm.obs_rms.mean) / np.sqrt(norm.obs_rms.var + norm.epsilon),
        -norm.clip_obs,
        norm.clip_obs,
    )
    expected, _ = model.predict(normed.astype(np.float32), deterministic=True)
    exported = DeployedPolicy(runs / "ppo_onnx")
    np.testing.assert_allclose(exported.act(obs), expected, atol=1e-5, rtol=0)
    assert exported.spec["action"]["mode"] == "residual"
    assert len(exported.spec["normalization"]["mean"]) == obs.shape[1]


def test_the_runtime_needs_neither_torch_nor_stable_baselines3(runs, tmp_path):
    obs = _recorded_observations("grf", 50)
    expected = DeployedPolicy(runs / "dagger_onnx").act(obs)
    np.save(tmp_path / "obs.npy", obs)
    code = (
        "import sys\n"
        "for m in ('torch', 'stable_baselines3'): sys.modules[m] = None\n"
        "import numpy as np\n"
        "from so3loco.policies.deployed import DeployedPolicy\n"
        f"p = DeployedPolicy({str(runs / 'dagger_onnx')!r})\n"
        f"np.save({str(tmp_path / 'act.npy')!r}, p.act(np.load({str(tmp_path / 'obs.npy')!r})))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    np.testing.assert_allclose(np.load(tmp_path / "act.npy"), expected, atol=1e-6, rtol=0)


def test_eval_of_the_export_gives_the_episodes_of_the_zip(runs, tmp_path):
    from so3loco.train.evaluate import evaluate

    kwargs = dict(env_id="QuadrupedSRB-v0", episodes=2, seed=5, seconds=1.0, progress=False)
    zipped = evaluate(str(runs / "dagger" / "student.zip"), **kwargs)["policy"]
    exported = evaluate(str(runs / "dagger_onnx"), **kwargs)["policy"]
    assert exported["kind"] == "exported student (grf)"
    for key in ("mean_return", "falls", "rmse_velocity"):
        assert exported[key] == pytest.approx(zipped[key], rel=1e-4, abs=1e-6), key


def test_an_export_is_refused_where_it_would_replace_or_mislead(runs, tmp_path, capsys):
    out = runs / "dagger_onnx"
    assert cli.main(["export", str(runs / "dagger"), "--out", str(out)]) == 2
    assert "exists; pass --overwrite" in capsys.readouterr().err
    assert cli.main(["export", str(tmp_path), "--out", str(tmp_path / "x")]) == 2
    assert "is not a trained run" in capsys.readouterr().err and not (tmp_path / "x").exists()
    copy = tmp_path / "copy"
    copy.mkdir()
    (copy / SPEC_FILE).write_text((out / SPEC_FILE).read_text())
    graph = bytearray((out / ONNX_FILE).read_bytes())
    graph[-1] ^= 1  # one bit of a weight
    (copy / ONNX_FILE).write_bytes(bytes(graph))
    with pytest.raises(ValueError, match="is not the graph policy.json was written with"):
        DeployedPolicy(copy)
    spec = json.loads((out / SPEC_FILE).read_text())
    (copy / SPEC_FILE).write_text(json.dumps({**spec, "format": "other/9"}))
    with pytest.raises(ValueError, match="is format 'other/9'"):
        DeployedPolicy(copy)
