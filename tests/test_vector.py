"""The native vector env against Gymnasium's SyncVectorEnv of the same envs."""

import os
import signal
import time

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import SyncVectorEnv, VectorEnv

import so3loco.envs  # noqa: F401
from so3loco.envs.vectorized.vector import AUTORESET_MODES, LeggedVectorEnv
from so3loco.envs.vectorized.vector_infos import concat_infos, stack_infos

ID = "so3loco/QuadrupedSRB-v0"


def _assert_same_infos(a: dict, b: dict, path=""):
    assert set(a) == set(b), (path, set(a) ^ set(b))
    for key in a:
        if isinstance(a[key], dict):
            _assert_same_infos(a[key], b[key], f"{path}{key}.")
        elif a[key].dtype == object:
            for x, y in zip(a[key], b[key], strict=True):
                if isinstance(x, dict):
                    _assert_same_infos(
                        {k: np.asarray(v) for k, v in x.items() if not isinstance(v, dict)},
                        {k: np.asarray(v) for k, v in y.items() if not isinstance(v, dict)},
                    )
                else:
                    np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=path + key)
        else:
            np.testing.assert_array_equal(a[key], b[key], err_msg=path + key)
            assert (a[key].dtype, a[key].shape) == (b[key].dtype, b[key].shape), path + key


def _twins(mode, workers=1, **kwargs):
    kwargs = dict(action_mode="residual", push_force=(0.0, 80.0), max_episode_steps=5, **kwargs)
    ours = gym.make_vec(ID, num_envs=3, autoreset_mode=mode, workers=workers, **kwargs)
    theirs = gym.make_vec(
        ID,
        num_envs=3,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": AUTORESET_MODES[mode]},
        **kwargs,
    )
    return ours, theirs


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_the_vector_env_steps_as_syncvectorenv_does(mode):
    """Seeds, the time limit, autoreset and the info layout: identical, step by step."""
    ours, theirs = _twins(mode)
    assert isinstance(ours.unwrapped, LeggedVectorEnv) and isinstance(theirs, SyncVectorEnv)
    assert ours.observation_space == theirs.observation_space
    assert ours.action_space == theirs.action_space
    assert ours.metadata["autoreset_mode"] is AUTORESET_MODES[mode]
    a, b = ours.reset(seed=7), theirs.reset(seed=7)
    np.testing.assert_array_equal(a[0], b[0])
    _assert_same_infos(a[1], b[1])
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(13):  # two episodes of 5 steps each and their autoresets
        action = rng.uniform(-0.3, 0.3, ours.action_space.shape)
        a, b = ours.step(action), theirs.step(action)
        for x, y in zip(a[:4], b[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        _assert_same_infos(a[4], b[4])
        ended += int(np.sum(a[2] | a[3]))
    assert ended >= 6  # every env ended at least twice
    ours.close()
    theirs.close()


def test_env_i_is_the_single_env_with_seed_plus_i():
    vec = gym.make_vec(ID, num_envs=4, command=(1.0, 0.0, 0.0), action_mode="residual")
    obs, _ = vec.reset(seed=11)
    singles = [gym.make(ID, command=(1.0, 0.0, 0.0), action_mode="residual") for _ in range(4)]
    single_obs = [env.reset(seed=11 + i)[0] for i, env in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.stack(single_obs))
    for _ in range(20):
        obs, reward, *_ = vec.step(np.zeros((4, 12)))
        for i, env in enumerate(singles):
            o, r, *_ = env.step(np.zeros(12))
            np.testing.assert_allclose(obs[i], o, rtol=0, atol=1e-6)
            assert reward[i] == r


@pytest.mark.forks
def test_two_worker_processes_give_the_same_steps_as_one():
    ours, theirs = _twins("next_step", workers=2)
    assert ours.unwrapped.shard_sizes == [2, 1]
    a, b = ours.reset(seed=3), theirs.reset(seed=3)
    np.testing.assert_array_equal(a[0], b[0])
    for _ in range(7):
        action = np.full(ours.action_space.shape, 0.1)
        a, b = ours.step(action), theirs.step(action)
        for x, y in zip(a[:4], b[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        _assert_same_infos(a[4], b[4])
    assert ours.unwrapped.call("robot")[0].name == "quadruped"
    ours.close()
    theirs.close()


@pytest.mark.forks
def test_a_bad_env_argument_fails_before_any_worker_starts():
    with pytest.raises(ValueError, match="residual_scale"):
        gym.make_vec(ID, num_envs=2, workers=2, residual_scale=-1.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(num_envs=0), "num_envs"),
        (dict(num_envs=2, workers=3), r"workers must be an integer in \[1, 2\]"),
        (dict(num_envs=2, autoreset_mode="disabled"), "valid: \\['next_step', 'same_step'\\]"),
    ],
)
def test_bad_vector_arguments_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LeggedVectorEnv(**kwargs)


def test_bad_seeds_and_actions_are_refused():
    # one process (with two workers: test_bad_input_is_refused_in_the_driver_…, marked forks)
    vec = LeggedVectorEnv(num_envs=2, workers=1)
    with pytest.raises(ValueError, match="one seed per env"):
        vec.reset(seed=[1, 2, 3])
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions have shape \(12,\), expected \(2, 12\)"):
        vec.step(np.zeros(12))
    vec.close()


def test_shard_infos_join_with_masks_for_keys_some_shards_lack():
    a = {"x": np.array([1.0, 2.0]), "_x": np.array([True, True]), "d": {"y": np.array([1, 0])}}
    a["_d"] = np.array([True, False])
    a["d"]["_y"] = np.array([True, False])
    b = {"z": np.array(["s"], dtype=object), "_z": np.array([True])}
    out = concat_infos([a, b], [2, 1])
    np.testing.assert_array_equal(out["x"], [1.0, 2.0, 0.0])
    np.testing.assert_array_equal(out["_x"], [True, True, False])
    assert list(out["z"]) == [None, None, "s"] and list(out["_z"]) == [False, False, True]
    np.testing.assert_array_equal(out["d"]["y"], [1, 0, 0])
    np.testing.assert_array_equal(out["_d"], [True, False, False])


def _sb3_twins(n=3, steps=5):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from so3loco.train.rollout import Task, make_env
    from so3loco.train.sb3_vec import SB3VectorEnv

    task = dict(action_mode="residual", speed=1.0, push=80.0, seconds=steps * 0.025)
    vec = Task(ID, speed=1.0, push=80.0, seconds=steps * 0.025).make_vector(
        "residual", n, autoreset_mode="same_step"
    )
    ours = SB3VectorEnv(vec)
    theirs = DummyVecEnv([lambda: make_env(ID, **task) for _ in range(n)])
    for venv in (ours, theirs):
        venv.seed(4)
    return ours, theirs


@pytest.mark.forks
def test_the_sb3_adapter_steps_as_dummyvecenv_does():
    """Observations, rewards, dones and SB3's episode-end infos, across autoresets."""
    ours, theirs = _sb3_twins()
    np.testing.assert_array_equal(ours.reset(), theirs.reset())
    rng = np.random.default_rng(1)
    for _ in range(12):
        action = rng.uniform(-0.3, 0.3, (3, 12)).astype(np.float32)
        ours.step_async(action)
        theirs.step_async(action)
        a, b = ours.step_wait(), theirs.step_wait()
        for x, y in zip(a[:3], b[:3], strict=True):
            np.testing.assert_array_equal(x, y)
        assert a[1].dtype == b[1].dtype
        for mine, sb3 in zip(a[3], b[3], strict=True):
            assert mine["TimeLimit.truncated"] == sb3["TimeLimit.truncated"]
            assert ("terminal_observation" in mine) == ("terminal_observation" in sb3)
            if "terminal_observation" in sb3:
                np.testing.assert_array_equal(
                    mine["terminal_observation"], sb3["terminal_observation"]
                )
            np.testing.assert_array_equal(mine["forces"], sb3["forces"])
            assert mine["errors"] == pytest.approx(sb3["errors"], rel=0, abs=0)
    assert ours.get_attr("robot")[0].name == "quadruped"
    assert ours.env_is_wrapped(object) == [False, False, False]
    ours.close()
    theirs.close()


@pytest.mark.forks
def test_ppo_learns_the_same_policy_through_the_adapter_as_through_dummyvecenv():
    pytest.importorskip("stable_baselines3")
    import torch
    from stable_baselines3 import PPO

    params = []
    for venv in _sb3_twins(n=2, steps=20):
        model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=2, seed=0, device="cpu")
        model.learn(total_timesteps=128)
        params.append(torch.cat([p.detach().flatten() for p in model.policy.parameters()]))
        venv.close()
    assert torch.equal(params[0], params[1])


def test_in_process_calls_resets_without_seeds_render_mode_and_close():
    vec = LeggedVectorEnv(num_envs=2, render_mode="rgb_array", push_force=(10.0, 20.0))
    assert vec.render_mode == "rgb_array"
    obs, info = vec.reset()  # unseeded: each env draws its own seed
    assert obs.shape == (2, vec.single_observation_space.shape[0]) and info["_time"].all()
    robots = vec.call("robot")
    assert len(robots) == 2 and robots[0].name == "quadruped"
    assert vec.call("errors")[1].keys() == {"velocity", "orientation", "position"}
    vec.close()
    with pytest.raises(RuntimeError, match="closed"):
        vec.step(np.zeros((2, 12)))


def test_a_worker_answers_each_command_and_sends_back_what_its_envs_raised():
    """The worker loop, run in a thread over a pipe (no fork): reset, step, call, an
    exception (sent as itself, for the driver to raise), close."""
    import threading
    from multiprocessing import Pipe

    from gymnasium.vector import AutoresetMode

    from so3loco.envs.vectorized.vector import _worker

    parent, child = Pipe()
    thread = threading.Thread(
        target=_worker, args=(child, 2, {}, 3, AutoresetMode.NEXT_STEP), daemon=True
    )
    thread.start()
    assert parent.recv() == ("ok", None)
    parent.send(("reset", ([0, 1], None)))
    status, (obs, info) = parent.recv()
    assert status == "ok" and obs.shape[0] == 2
    parent.send(("step", (np.zeros((2, 12)),)))
    status, (obs, rewards, term, trunc, info) = parent.recv()
    assert status == "ok" and rewards.shape == (2,) and not term.any()
    parent.send(("call", ("robot", (), {})))
    status, robots = parent.recv()
    assert status == "ok" and [r.name for r in robots] == ["quadruped", "quadruped"]
    parent.send(("step", (np.zeros((2, 5)),)))  # the wrong shape: the env raises
    status, raised = parent.recv()
    assert status == "raised" and isinstance(raised, ValueError)
    assert "action has shape" in str(raised)
    parent.send(("close", ()))
    assert parent.recv() == ("ok", None)
    thread.join(timeout=10)
    assert not thread.is_alive()


def test_missing_shard_infos_are_zeros_of_the_present_ones_shape_and_dtype():
    a = {"m": np.ones((2, 3), dtype=np.int32), "_m": np.array([True, True])}
    out = concat_infos([a, {}], [2, 1])
    assert out["m"].shape == (3, 3) and out["m"].dtype == np.int32
    np.testing.assert_array_equal(out["m"][2], 0)
    np.testing.assert_array_equal(out["_m"], [True, True, False])


def _gymnasium_fold(infos: list[dict]) -> dict:
    """Gymnasium's own layout: ``VectorEnv._add_info`` folded over the envs in order."""
    holder = type("Holder", (), {"num_envs": len(infos), "_add_info": VectorEnv._add_info})()
    out: dict = {}
    for i, info in enumerate(infos):
        out = holder._add_info(out, info, i)
    return out


def test_stacked_infos_are_gymnasiums_fold_key_for_key():
    rng = np.random.default_rng(0)
    values = {
        "t": lambda: float(rng.normal()),
        "k": lambda: int(rng.integers(5)),
        "b": lambda: bool(rng.integers(2)),
        "f32": lambda: np.float32(rng.normal()),
        "flag": lambda: np.bool_(rng.integers(2)),  # not an np.number: an object array
        "name": lambda: str(rng.integers(3)),
        "vec": lambda: rng.normal(size=3),
        "ints": lambda: rng.integers(9, size=(2, 2)).astype(np.int32),
        "final_obs": lambda: rng.normal(size=4).astype(np.float32),
        "nested": lambda: {"x": float(rng.normal()), "deep": {"y": rng.normal(size=2)}},
        "one": lambda: {"z": int(rng.integers(3))},
        # the same key as a float or an int, an array of floats or of ints: the first env's
        # kind decides, the others are cast (or, for a str among numbers, an object array)
        "mixed": lambda: float(rng.normal()) if rng.random() < 0.5 else int(rng.integers(5)),
        "cast": lambda: rng.normal(size=2) if rng.random() < 0.5 else rng.integers(9, size=2),
    }
    for trial in range(30):
        keep = 0.6 if trial % 3 else 1.0  # some keys missing, or every env with every key
        infos = [{k: make() for k, make in values.items() if rng.random() < keep} for _ in range(5)]
        ours, theirs = stack_infos(infos), _gymnasium_fold(infos)
        assert list(ours) == list(theirs), trial
        _assert_same_infos(ours, theirs)


def test_shards_packed_apart_are_laid_out_as_gymnasiums_fold_of_all_their_envs():
    """Each shard packs its infos where it stepped them (pickled, as a worker sends them) and
    the packs are laid out together: Gymnasium's fold over every env, whether the shards'
    structures agree (one pass) or not (each laid out, then joined). A structure a worker
    meets first comes with one of its infos; ``_LAYOUTS`` (private) is emptied to play a
    driver that has not met it."""
    import pickle

    from so3loco.envs.vectorized import vector_infos

    rng = np.random.default_rng(1)

    def info(extra: bool) -> dict:
        out = {
            "t": float(rng.normal()),
            "vec": rng.normal(size=3),
            "name": "mpc",
            "nested": {"k": int(rng.integers(4)), "ok": bool(rng.integers(2))},
        }
        if extra:
            out["final_obs"] = rng.normal(size=2)
        return out

    for extras in ((False, False, False), (False, True, False), (True, True, True)):
        shards = [[info(e) for _ in range(size)] for e, size in zip(extras, (2, 3, 1), strict=True)]
        vector_infos._LAYOUTS.clear()
        parts = [pickle.loads(pickle.dumps(vector_infos.pack_infos(s))) for s in shards]
        vector_infos._LAYOUTS.clear()  # the calling process has met none of them
        ours = vector_infos.unpack_infos(parts)
        theirs = _gymnasium_fold([i for s in shards for i in s])
        assert list(ours) == list(theirs), extras
        _assert_same_infos(ours, theirs)
        again = vector_infos.pack_infos(shards[0])
        assert again[0] == "packed" and again[3] is None  # sent once per structure


@pytest.mark.forks
@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_step_envs_gives_each_env_s_own_info_of_the_vector_layout(mode):
    kwargs = dict(action_mode="residual", push_force=(0.0, 80.0), max_episode_steps=4)
    a = gym.make_vec(ID, num_envs=3, workers=2, autoreset_mode=mode, **kwargs)
    b = gym.make_vec(ID, num_envs=3, workers=2, autoreset_mode=mode, **kwargs)
    a.reset(seed=2)
    b.reset(seed=2)
    ended = 0
    for _ in range(9):
        action = np.full(a.action_space.shape, 0.1)
        x, y = a.step(action), b.unwrapped.step_envs(action)
        for u, v in zip(x[:4], y[:4], strict=True):
            np.testing.assert_array_equal(u, v)
        assert isinstance(y[4], list) and len(y[4]) == 3
        _assert_same_infos(x[4], stack_infos(y[4]))
        ended += int(np.sum(x[2] | x[3]))
    assert ended >= 3  # the episodes ended and were reset on the way
    a.close()
    b.close()


def test_waiting_processes_poll_only_where_each_has_a_core(monkeypatch):
    from so3loco.envs.vectorized import vector

    monkeypatch.setattr(vector, "_cores", lambda: 2)
    assert LeggedVectorEnv(num_envs=2, workers=1).spin_wait == 0.0  # no one to wait for
    with pytest.raises(ValueError, match="spin_wait"):
        LeggedVectorEnv(num_envs=2, spin_wait=-1.0)
    monkeypatch.setattr(vector, "_cores", lambda: 1)
    vec = LeggedVectorEnv(num_envs=2, workers=2)  # more processes than cores: sleep at once
    assert vec.spin_wait == 0.0
    vec.close()


def test_wait_returns_on_data_while_polling_and_after_it():
    import multiprocessing as mp
    import threading

    from so3loco.envs.vectorized.vector import _wait

    for spin, delay in ((0.2, 0.02), (0.01, 0.1)):  # data during the polling, then after
        a, b = mp.Pipe()
        sent = threading.Event()

        def send(b=b, sent=sent):
            b.send("x")
            sent.set()

        threading.Timer(delay, send).start()
        _wait(a, spin)
        # it returned because the data is there, not before (no clock in the assertion)
        assert a.poll(0) and a.recv() == "x"
        assert sent.wait(1.0)


@pytest.mark.forks
def test_bench_vec_runs_each_spin_setting_beside_the_single_env():
    from so3loco.train.bench_vec import bench_vec, format_bench_vec, vec_table

    r = bench_vec(
        ID,
        num_envs=(2,),
        workers=(1, 2),
        env_steps=8,
        repeats=1,
        progress=False,
        spin_waits=(0.0, 0.002),
    )
    rows = [(row["num_envs"], row["workers"], row["spin_wait"]) for row in r["settings"]]
    assert rows == [(2, 1, 0.0), (2, 2, 0.0), (2, 2, 0.002)]
    assert all(
        row["env_steps_per_s"] > 0 and row["single_env_steps_per_s"] > 0 for row in r["settings"]
    )
    assert "0.002" in format_bench_vec(r) and len(r["machine_spin_s"]) == 2
    one, *two = r["settings"]  # the breakdown: one-worker rows only
    assert one["loop_ratio"] > 0 and one["step_envs_ratio"] > 0
    assert not any("loop_ratio" in row or "step_envs_ratio" in row for row in two)
    table = vec_table(r).split("\n")
    assert len({line.count("|") for line in table}) == 1  # every row has every column
    assert f"| {one['loop_ratio']:.2f} | {one['step_envs_ratio']:.2f} |" in table[2]
    assert "parallel_capacity" not in one  # a W > 1 row has its own control, before / after
    assert all(
        len(row["parallel_capacity"]) == 2 and min(row["parallel_capacity"]) > 0 for row in two
    )
    before, after = two[0]["parallel_capacity"]
    assert f"| {before:.2f}× / {after:.2f}× |" in table[3]


@pytest.mark.forks
def test_bad_input_is_refused_in_the_driver_and_the_env_stays_usable():
    env = gym.make_vec("so3loco/QuadrupedSRB-v0", num_envs=3, workers=2)
    try:
        env.reset(seed=0)
        good = np.zeros(env.action_space.shape, np.float32)
        nan = good.copy()
        nan[1, 0] = np.nan
        for actions, match in (
            (nan, "env 1"),
            (good.astype(complex), "real numbers"),
            (np.full(env.action_space.shape, "a"), "real numbers"),
            (good.astype(bool), "real numbers"),
        ):
            with pytest.raises(ValueError, match=match):
                env.step(actions)
        with pytest.raises(ValueError, match="-4"):
            env.reset(seed=-4)
        with pytest.raises(ValueError, match="-1"):
            env.reset(seed=[0, -1, 2])
        with pytest.raises(ValueError, match="unknown reset options"):
            env.reset(options={"spin": 1.0})
        obs, *_ = env.step(good)  # still usable, every worker alive
        assert obs.shape[0] == 3 and np.isfinite(obs).all()
    finally:
        env.close()


@pytest.mark.forks
def test_a_worker_killed_between_steps_is_named_with_its_exit_code():
    import os
    import signal

    env = gym.make_vec("so3loco/QuadrupedSRB-v0", num_envs=3, workers=3)
    env.reset(seed=0)
    victim = env.unwrapped.worker_processes[1]  # the second worker process
    os.kill(victim.pid, signal.SIGKILL)
    victim.join(timeout=10)
    with pytest.raises(RuntimeError, match=r"worker 1 .*exit code -9"):
        env.step(np.zeros(env.action_space.shape, np.float32))
    with pytest.raises(RuntimeError, match="closed"):
        env.step(np.zeros(env.action_space.shape, np.float32))


@pytest.mark.forks
def test_the_default_uses_the_cores_the_process_may_run_on_capped_by_num_envs(monkeypatch):
    from so3loco.envs.vectorized import vector
    from so3loco.envs.vectorized.vector import LeggedVectorEnv

    for cores, n, expected in ((2, 4, 2), (2, 1, 1), (1, 3, 1)):
        monkeypatch.setattr(vector, "_cores", lambda c=cores: c)
        vec = LeggedVectorEnv(num_envs=n)
        assert len(vec.shard_sizes) == expected and len(vec.worker_processes) == expected - 1
        vec.close()


def test_close_from_another_thread_waits_for_the_step_then_says_closed():
    import threading

    env = gym.make_vec(ID, num_envs=2, workers=2)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape)
    errors, steps = [], []

    def stepping():
        try:
            for _ in range(10_000):
                env.step(zero)
                steps.append(1)
        except Exception as exc:  # noqa: BLE001 - what the stepping thread meets
            errors.append(exc)

    thread = threading.Thread(target=stepping)
    thread.start()
    while len(steps) < 5:
        time.sleep(0.01)
    env.close()
    thread.join(timeout=30)
    assert not thread.is_alive()
    assert len(errors) == 1 and isinstance(errors[0], RuntimeError), errors
    assert "closed" in str(errors[0])
    assert not any(p.is_alive() for p in env.unwrapped.worker_processes)


def test_a_wait_spins_then_sleeps_and_keeps_to_its_timeout():
    """The vector env's wait for a worker, on a bare pipe (``_wait`` is private: the
    mutation run leaves out the tests that start worker processes, so this one has none):
    an answer is seen at once, spinning or not; with none, it gives up at the timeout."""
    import multiprocessing as mp

    from so3loco.envs.vectorized.vector import _wait

    ours, theirs = mp.Pipe()
    try:
        for spin in (0.0, 0.05):
            start = time.perf_counter()
            assert not _wait(ours, spin, timeout=0.2)
            assert 0.19 < time.perf_counter() - start < 0.9  # poll(1) would take 1 s
            theirs.send("ok")
            start = time.perf_counter()
            assert _wait(ours, spin, timeout=5.0) and ours.recv() == "ok"
            assert time.perf_counter() - start < 0.5
    finally:
        ours.close()
        theirs.close()


def test_a_stopped_worker_is_named_after_the_timeout_and_the_env_closes():
    env = gym.make_vec(ID, num_envs=2, workers=2, timeout=2.0)
    env.reset(seed=0)
    victim = env.unwrapped.worker_processes[0]
    os.kill(victim.pid, signal.SIGSTOP)
    try:
        start = time.perf_counter()
        with pytest.raises(
            RuntimeError,
            match=rf"worker 0 \(pid {victim.pid}\) did not answer "
            r"in 2 s",
        ):
            env.step(np.zeros(env.action_space.shape))
        # reported at the timeout: the stopped worker is killed then, not waited on again (it
        # took 3 x the timeout: the close's answer and the join waited on it too)
        assert time.perf_counter() - start < 2.0 + 1.5
        victim.join(timeout=10)
        assert not victim.is_alive()  # killed, stopped as it was
        with pytest.raises(RuntimeError, match="closed"):
            env.step(np.zeros(env.action_space.shape))
    finally:
        if victim.is_alive():
            os.kill(victim.pid, signal.SIGKILL)
    with pytest.raises(ValueError, match="timeout"):
        gym.make_vec(ID, num_envs=2, workers=1, timeout=0.0)


@pytest.mark.forks
@pytest.mark.parametrize("workers", [1, 2])
def test_a_worker_side_exception_reaches_the_caller_as_itself_and_the_env_goes_on(workers):
    """What one process raises, the vector env raises with ``workers=2`` too (it closed the
    whole env: "a so3loco vector env worker failed"); only a dead worker closes it."""
    from gymnasium.error import ResetNeeded

    env = gym.make_vec(
        ID, num_envs=2, workers=workers, render_mode="rgb_array", width=32, height=24
    )
    try:
        with pytest.raises(ResetNeeded, match="reset"):
            env.render()
        env.reset(seed=0)
        with pytest.raises(AttributeError, match="no_such_method"):
            env.call("no_such_method")
        with pytest.raises(ValueError, match="vx"):
            env.call("set_command", (9.0, 0.0, 0.0))
        obs, *_ = env.step(np.zeros(env.action_space.shape))
        assert obs.shape[0] == 2 and np.isfinite(obs).all()
        env.set_attr("probe_value", [3, 4])
        assert env.get_attr("probe_value") == (3, 4)
        env.set_attr("probe_value", 7)
        assert env.get_attr("probe_value") == (7, 7)
        with pytest.raises(ValueError, match="one value per env"):
            env.set_attr("probe_value", [1, 2, 3])
        for seed in (True, "7", 1.5):
            with pytest.raises(ValueError, match="seed must be"):
                env.reset(seed=seed)
    finally:
        env.close()
