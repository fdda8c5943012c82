"""``so3loco bench vec``: env steps/s of the native vector env, beside the single env.

Every setting (number of envs N, worker processes W) steps a ``gym.make_vec`` env with the
controller in every step (``"residual"`` mode, zero residual) for ``repeats`` chunks of about
``env_steps / repeats`` env steps; each chunk is followed by a chunk of the single env
(``gym.make``, the same kwargs), so load drifts over both alike. The figures are medians over
the chunks, the ratio the median of the chunks' ratios. Settings with one worker, and the
single env, run pinned to one core (where the OS lets a process pin itself); settings with
W > 1 use W cores. ``machine_parallel_capacity`` is the control: how much more work the
machine did in W processes at once than in one (:func:`~so3loco.train.machine.
parallel_capacity`), measured before and after the run; a W > 1 row has its own,
``parallel_capacity``, measured just before its vector env is made and just after it is
closed (on a shared host the cores come and go within a run: a row is read against its
own control).

A one-worker row also splits its cost against the single env, measured in the same chunks:
``loop_ratio``, N single envs (``gym.make``) stepped one after another in a Python loop (what
N envs cost in one process with no vector env: their caches), and ``step_envs_ratio``, the
vector env's :meth:`~so3loco.envs.vectorized.vector.LeggedVectorEnv.step_envs` (its loop
without Gymnasium's info layout). ``ratio_to_single`` less ``step_envs_ratio`` is then
what the layout costs, ``step_envs_ratio`` less ``loop_ratio`` the vector env's own loop.
"""

from __future__ import annotations

import gc
import os
import time

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from .rollout import resolve_env_id

__all__ = ["bench_vec", "format_bench_vec", "vec_table"]


def _pin(cores: set[int] | None) -> None:
    if cores is not None and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, cores)


def _vector_rate(step, actions, steps: int) -> float:
    """Env steps/s of a vector env's ``step`` (or ``step_envs``), called ``steps`` times."""
    start = time.perf_counter()
    for _ in range(steps):
        step(actions)
    return actions.shape[0] * steps / (time.perf_counter() - start)


def _loop_rate(envs: list, action, steps: int) -> float:
    """Env steps/s of single envs stepped one after another, ``steps`` times round (one env:
    the single env's rate), each reset when its episode ends."""
    start = time.perf_counter()
    for _ in range(steps):
        for env in envs:
            _, _, term, trunc, _ = env.step(action)
            if term or trunc:
                env.reset()
    return len(envs) * steps / (time.perf_counter() - start)


def bench_vec(
    env_id: str,
    num_envs: tuple[int, ...] = (1, 16, 64, 256),
    workers: tuple[int, ...] = (1, 2),
    env_steps: int = 4000,
    repeats: int = 3,
    speed: float = 1.0,
    seed: int = 0,
    progress: bool = True,
    spin_waits: tuple[float | None, ...] = (None,),
) -> dict:
    """Env steps/s per (N, W) and of the single env; see the module docstring.

    ``spin_waits``: the vector env's ``spin_wait`` settings to run each W > 1 row with
    (None: its default); a row records the one it ran with.
    """
    from .machine import parallel_capacity, spin_seconds

    env_id = resolve_env_id(env_id)
    capacity_before = parallel_capacity(max(workers))
    spin_before = spin_seconds()
    kwargs = dict(action_mode="residual", command=(float(speed), 0.0, 0.0))
    all_cores = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    one_core = {min(all_cores)} if all_cores else None
    single = gym.make(env_id, **kwargs)
    single.reset(seed=seed)
    zero = np.zeros(single.action_space.shape)
    settings = [
        (n, w, spin)
        for n in num_envs
        for w in workers
        if w <= n
        for spin in (spin_waits if w > 1 else (None,))
    ]
    if not settings:
        raise ValueError(
            f"--workers {','.join(map(str, workers))} are each more than --num-envs "
            f"{','.join(map(str, num_envs))}: a worker needs an env of its own"
        )
    rows = []
    bar = tqdm(total=len(settings) * repeats, desc="bench vec", disable=not progress)
    try:
        for n, w, spin in settings:
            _pin(one_core if w == 1 else all_cores)
            control = [parallel_capacity(w)] if w > 1 else []
            vec = gym.make_vec(env_id, num_envs=n, workers=w, spin_wait=spin, **kwargs)
            vec.reset(seed=seed)
            actions = np.zeros(vec.action_space.shape)
            _vector_rate(vec.step, actions, 3)  # warm-up: first solves, worker start
            chunk = max(env_steps // (repeats * n), 2)
            loop = []
            if w == 1:  # the breakdown's N single envs, as the vector env seeds them
                loop = [gym.make(env_id, **kwargs) for _ in range(n)]
                for i, env in enumerate(loop):
                    env.reset(seed=seed + i)
                _loop_rate(loop, zero, 2)
                _vector_rate(vec.step_envs, actions, 2)
            vec_rates, single_rates, loop_rates, step_envs_rates = [], [], [], []
            for _ in range(repeats):
                _pin(one_core if w == 1 else all_cores)
                vec_rates.append(_vector_rate(vec.step, actions, chunk))
                _pin(one_core)
                single_rates.append(_loop_rate([single], zero, max(chunk * n // max(w, 1), 50)))
                if loop:
                    loop_rates.append(_loop_rate(loop, zero, chunk))
                    step_envs_rates.append(_vector_rate(vec.step_envs, actions, chunk))
                bar.update()
            spin_used = vec.unwrapped.spin_wait
            for env in (vec, *loop):
                env.close()
            # each env's MjData reserves its arena (about 14 MB): with hundreds alive, the
            # next fork (a worker, the capacity control) is refused memory
            del vec, loop, env
            gc.collect()
            if control:
                _pin(all_cores)
                control.append(parallel_capacity(w))
            vec_rates, single_rates = np.array(vec_rates), np.array(single_rates)
            row = {
                "num_envs": n,
                "workers": w,
                "spin_wait": spin_used,
                "env_steps": int(chunk * n * repeats),
                "env_steps_per_s": float(np.median(vec_rates)),
                "single_env_steps_per_s": float(np.median(single_rates)),
                "ratio_to_single": float(np.median(vec_rates / single_rates)),
            }
            if control:
                row["parallel_capacity"] = control
            if loop_rates:
                row["loop_ratio"] = float(np.median(np.array(loop_rates) / single_rates))
                row["step_envs_ratio"] = float(np.median(np.array(step_envs_rates) / single_rates))
            rows.append(row)
    finally:
        bar.close()
        single.close()
        _pin(all_cores)
    return {
        "env_id": env_id,
        "mode": "residual (controller in every step, zero residual)",
        "machine_parallel_capacity": [capacity_before, parallel_capacity(max(workers))],
        "machine_spin_s": [spin_before, spin_seconds()],
        "speed": speed,
        "seed": seed,
        "repeats": repeats,
        "cores": len(all_cores) if all_cores else os.cpu_count(),
        "settings": rows,
    }


def format_bench_vec(r: dict) -> str:
    from .machine import spin_note

    lines = [
        f"{r['env_id']}, {r['mode']}, medians of {r['repeats']} chunks",
        f"(the machine ran {r['machine_parallel_capacity'][0]:.2f}x / "
        f"{r['machine_parallel_capacity'][1]:.2f}x one process's work, before / after, in "
        f"{max(row['workers'] for row in r['settings'])} processes at once)",
        *([spin_note(r["machine_spin_s"])] if "machine_spin_s" in r else []),
        f"{'envs':>5} {'workers':>7} {'spin s':>6} {'steps/s':>9} {'single env':>10} "
        f"{'ratio':>6} {'loop':>6} {'step_envs':>9} {'row control':>13}",
    ]
    for row in r["settings"]:
        lines.append(
            f"{row['num_envs']:>5} {row['workers']:>7} {row.get('spin_wait', 0.0):>6.3f} "
            f"{row['env_steps_per_s']:>9.0f} "
            f"{row['single_env_steps_per_s']:>10.0f} {row['ratio_to_single']:>6.2f} "
            f"{_ratio(row, 'loop_ratio'):>6} {_ratio(row, 'step_envs_ratio'):>9} "
            f"{_control(row, 'x'):>13}"
        )
    return "\n".join(lines)


def _ratio(row: dict, key: str) -> str:
    return f"{row[key]:.2f}" if key in row else ""


def _control(row: dict, times: str) -> str:
    """A W > 1 row's own parallel capacity, before / after it ("" where it has none)."""
    if "parallel_capacity" not in row:
        return ""
    before, after = row["parallel_capacity"]
    return f"{before:.2f}{times} / {after:.2f}{times}"


def vec_table(r: dict) -> str:
    """One run as the results README's markdown table: a row per setting (a W > 1 row with
    its own control), then the machine's control (its parallel capacity and speed probe,
    before / after the run)."""
    lines = [
        "| envs | workers | spin_wait (s) | env steps/s | single env, same run | ratio "
        "| N single envs in a loop | step_envs | parallel capacity, before / after the row |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in r["settings"]:
        lines.append(
            f"| {row['num_envs']} | {row['workers']} | {row.get('spin_wait', 0.0):g} "
            f"| {row['env_steps_per_s']:.0f} | {row['single_env_steps_per_s']:.0f} "
            f"| {row['ratio_to_single']:.2f} | {_ratio(row, 'loop_ratio')} "
            f"| {_ratio(row, 'step_envs_ratio')} | {_control(row, '×')} |"
        )
    cap, spin = r["machine_parallel_capacity"], r["machine_spin_s"]
    lines.append(
        f"| the machine, before / after | parallel capacity {cap[0]:.2f}× / {cap[1]:.2f}× "
        f"| speed probe {spin[0]:.3f} / {spin[1]:.3f} s | | | | | | |"
    )
    return "\n".join(lines)
