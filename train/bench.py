"""Solve-time benchmark: every controller × formulation × back-end on one closed-loop trajectory.

The trajectory is recorded once with the default NMPC in the loop (with pushes); each
combination then solves the recorded (state, problem) sequence in order with a fresh
controller, so warm starts chain as they would in the loop. Times are whole solves. The
NMPC runs every formulation and back-end; the convex MPC (``--controllers nmpc,convex_mpc``)
has one QP form (condensed) and runs every back-end.
Pin it to one core for figures you quote: ``OMP_NUM_THREADS=1 taskset -c 0 so3loco bench nmpc``.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from so3loco.controller import (
    BACKENDS,
    CONTROLLER_ALIASES,
    CONTROLLERS,
    FORMULATIONS,
    NMPCConfig,
    default_settings,
    make_controller,
    prepare_gait,
)

from .machine import spin_note, spin_seconds
from .rollout import episode_steps, make_env, resolve_env_id

__all__ = [
    "record_problems",
    "bench_nmpc",
    "format_bench",
    "nmpc_table",
    "loops_table",
    "threads_table",
    "env_table",
]

_ROBOT_IDS = {
    "monopod": "MonopodSRB-v0",
    "biped": "BipedSRB-v0",
    "tripod": "TripodSRB-v0",
    "quadruped": "QuadrupedSRB-v0",
    "quintaped": "QuintapedSRB-v0",
}


def record_problems(
    env_id: str, gait: str | None, speed: float, push: float, seconds: float, seed: int
) -> list:
    """(state, problem) at every step of one closed-loop episode with the default NMPC."""
    env = make_env(env_id, "residual", gait, speed, push, seconds)
    env.reset(seed=seed)
    u = env.unwrapped
    out = []
    zero = np.zeros(env.action_space.shape)
    for _ in range(episode_steps(seconds)):
        problem = u.plan_problem()
        out.append((u.state, problem))
        _, _, term, trunc, _ = env.step(zero)
        if term or trunc:
            break
    env.close()
    return out


def bench_nmpc(
    robot: str = "quadruped",
    gait: str | None = None,
    backends: tuple[str, ...] = tuple(sorted(BACKENDS)),
    formulations: tuple[str, ...] = FORMULATIONS,
    speed: float = 1.5,
    push: float = 100.0,
    seconds: float = 10.0,
    seed: int = 0,
    progress: bool = True,
    env: str | None = None,
    controllers: tuple[str, ...] = ("nmpc",),
) -> dict:
    """Solve times (ms) and iterations per combination, with ratios to the fastest p50.

    ``env`` (an id) overrides ``robot``: e.g. ``Quadruped-v0`` records the articulated loop.
    """
    if robot not in _ROBOT_IDS:
        raise ValueError(f"unknown robot {robot!r}; valid robots: {sorted(_ROBOT_IDS)}")
    for b in backends:
        if b not in BACKENDS:
            raise ValueError(f"unknown QP backend {b!r}; valid backends: {sorted(BACKENDS)}")
    for f in formulations:
        if f not in FORMULATIONS:
            raise ValueError(f"unknown formulation {f!r}; valid: {list(FORMULATIONS)}")
    for c in controllers:
        if CONTROLLER_ALIASES.get(c, c) not in CONTROLLERS:
            raise ValueError(f"unknown controller {c!r}; valid controllers: {sorted(CONTROLLERS)}")
    env_id = _ROBOT_IDS[robot] if env is None else resolve_env_id(env)
    problems = record_problems(env_id, gait, speed, push, seconds, seed)
    u = gym.make(resolve_env_id(env_id), gait=gait).unwrapped
    combos = []
    for name in dict.fromkeys(CONTROLLER_ALIASES.get(c, c) for c in controllers):
        # only the NMPC has the sparse formulation
        for form in formulations if name == "nmpc" else ("condensed",):
            for backend in backends:
                fields = {"formulation": form} if name == "nmpc" else {}
                cfg = default_settings(name, None, backend=backend, **fields)
                combos.append((name, form, backend, cfg))
    spin_before = spin_seconds()
    rows = [
        _time_solves(name, form, backend, cfg, u.robot, u.gait, problems, progress)
        for name, form, backend, cfg in combos
    ]
    best = min(r["p50_ms"] for r in rows)
    for r in rows:
        r["p50_ratio_to_fastest"] = r["p50_ms"] / best
    return {
        "machine_spin_s": [spin_before, spin_seconds()],
        "env_id": resolve_env_id(env_id),
        "robot": u.robot.name,
        "gait": gait or u.gait.name,
        "speed": speed,
        "push_max_n": push,
        "steps": len(problems),
        "seed": seed,
        "results": rows,
    }


def _warm_up(controller, gait, problems) -> None:
    """What an env does before its first step: the compiled kernels loaded (one untimed
    solve, then a reset) and the layouts of its gait's schedules built
    (:func:`~so3loco.controller.mpc.base.prepare_gait`)."""
    controller.solve(*problems[0])
    controller.reset()
    first = problems[0][1]
    prepare_gait(controller, gait, first.limits, first.surface_frame)


def _time_solves(name, form, backend, cfg, robot, gait, problems, progress) -> dict:
    """Solve the recorded problems in order with a fresh controller, warmed up as an env's
    (:func:`_warm_up`); one result row."""
    mpc = make_controller(name, robot, cfg)
    _warm_up(mpc, gait, problems)
    times, iters, qp_ms, failures = [], [], [], 0
    for state, problem in tqdm(
        problems, desc=f"{name} {form}+{backend}", disable=not progress, leave=False
    ):
        t0 = time.perf_counter()
        sol = mpc.solve(state, problem)
        times.append(1e3 * (time.perf_counter() - t0))
        iters.append(sol.iterations)
        qp_ms.append(sol.qp_ms)
        failures += sol.fallback
    t = np.asarray(times)
    return {
        "controller": name,
        "formulation": form,
        "backend": backend,
        "p50_ms": float(np.percentile(t, 50)),
        "p90_ms": float(np.percentile(t, 90)),
        "p99_ms": float(np.percentile(t, 99)),
        "max_ms": float(t.max()),
        "qp_share": float(np.sum(qp_ms) / np.sum(t)),
        "iterations_mean": float(np.mean(iters)),
        "iterations_max": int(np.max(iters)),
        "failures": int(failures),
    }


def format_bench(result: dict) -> str:
    head = (
        f"{'controller':<10} {'formulation':<11} {'backend':<7} {'p50 ms':>7} {'p90 ms':>7} "
        f"{'p99 ms':>7} {'max ms':>7} {'iters':>6} {'QP %':>5} {'x fastest':>9}"
    )
    lines = [
        f"{result['robot']} {result['gait']} {result['speed']} m/s, pushes 0-"
        f"{result['push_max_n']:.0f} N, {result['steps']} steps",
        *([spin_note(result["machine_spin_s"])] if "machine_spin_s" in result else []),
        head,
    ]
    for r in result["results"]:
        lines.append(
            f"{r.get('controller', 'nmpc'):<10} {r['formulation']:<11} {r['backend']:<7} "
            f"{r['p50_ms']:7.2f} {r['p90_ms']:7.2f} {r['p99_ms']:7.2f} {r['max_ms']:7.2f} "
            f"{r['iterations_mean']:6.2f} "
            f"{100 * r['qp_share']:5.1f} {r['p50_ratio_to_fastest']:9.2f}"
        )
    return "\n".join(lines)


def nmpc_table(result: dict) -> str:
    """One ``bench nmpc`` run as the results README's markdown table (the QP share "—"
    where DAQP runs inside the compiled loop, which times no QP apart)."""
    lines = [
        "| controller | formulation | back-end | p50 ms | p90 ms | p99 ms | max ms | iters "
        "| QP share | × fastest p50 |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result["results"]:
        share = r["qp_share"]
        share = "—" if share != share else f"{100 * share:.0f} %"  # NaN: not timed
        lines.append(
            f"| {r.get('controller', 'nmpc')} | {r['formulation']} | {r['backend']} "
            f"| {r['p50_ms']:.2f} | {r['p90_ms']:.2f} | {r['p99_ms']:.2f} | {r['max_ms']:.2f} "
            f"| {r['iterations_mean']:.2f} | {share} | {r['p50_ratio_to_fastest']:.2f} |"
        )
    return "\n".join(lines)


def loops_table(results: list[dict]) -> str:
    """``bench nmpc --env ID`` runs, one per env, as a markdown table: each loop's solve time
    (its first result: one formulation and back-end)."""
    lines = [
        "| loop | p50 (ms) | p90 (ms) | p99 (ms) | iterations |",
        "|---|---|---|---|---|",
    ]
    for result in results:
        r = result["results"][0]
        lines.append(
            f"| {result['env_id'].removeprefix('so3loco/')} ({result['robot']}, "
            f"{result['gait']}) | {r['p50_ms']:.2f} | {r['p90_ms']:.2f} | {r['p99_ms']:.2f} "
            f"| {r['iterations_mean']:.2f} |"
        )
    return "\n".join(lines)


def bench_env(
    env_id: str,
    steps: int = 400,
    seed: int = 0,
    gait: str | None = None,
    speed: float | None = None,
    repeats: int = 5,
) -> dict:
    """Env steps per second with the NMPC in the loop and with a zero ``"grf"`` action.

    On an SRB id the zero action also runs with the period stepped by ``mj_step`` (the
    fidelity's ``"mujoco"`` route) beside the compiled period; on an articulated id the NMPC
    also runs with MuJoCo stepped from Python around the same leg controller (route
    ``"python"``, the route over a relief). All envs step in alternating
    chunks of ``steps / repeats`` steps (resetting after a fall), so the machine's load drifts
    over them alike; the figures are the medians over the chunks, the ratios the medians of
    the chunks' ratios.
    """
    env_id = resolve_env_id(env_id)
    envs = {}
    srb = gym.spec(env_id).kwargs.get("fidelity") == "srb"
    runs = [("residual", None), ("grf", None)]
    runs.append(("grf", "mujoco") if srb else ("residual", "python"))
    for mode, route in runs:
        kwargs = dict(action_mode=mode, gait=gait)
        if speed is not None:
            kwargs["command"] = (speed, 0.0, 0.0)
        env = gym.make(env_id, **kwargs)
        if route is not None:
            env.unwrapped.fidelity.route = route
        env.reset(seed=seed)
        envs[(mode, route)] = env
    chunk = max(steps // repeats, 1)
    times = {key: [] for key in envs}
    resets = {key: 0 for key in envs}
    spin_before = spin_seconds()
    for _ in range(repeats):
        for key, env in envs.items():
            zero = np.zeros(env.action_space.shape, dtype=np.float32)
            elapsed = 0.0
            for _ in range(chunk):
                t0 = time.perf_counter()
                _, _, term, trunc, _ = env.step(zero)
                elapsed += time.perf_counter() - t0
                if term or trunc:
                    env.reset()
                    resets[key] += 1
            times[key].append(elapsed / chunk)
    for env in envs.values():
        env.close()
    nmpc, zero = np.array(times[("residual", None)]), np.array(times[("grf", None)])
    out = {
        "machine_spin_s": [spin_before, spin_seconds()],
        "env_id": env_id,
        "steps": chunk * repeats,
        "repeats": repeats,
        "seed": seed,
        "nmpc_steps_per_s": float(1.0 / np.median(nmpc)),
        "nmpc_ms_per_step": float(1e3 * np.median(nmpc)),
        "zero_action_steps_per_s": float(1.0 / np.median(zero)),
        "zero_action_ms_per_step": float(1e3 * np.median(zero)),
        "cost_ratio": float(np.median(nmpc / zero)),
        "nmpc_resets": resets[("residual", None)],
        "zero_action_resets": resets[("grf", None)],
    }
    if ("residual", "python") in times:
        stepped = np.array(times[("residual", "python")])
        out["nmpc_python_loop_ms_per_step"] = float(1e3 * np.median(stepped))
        out["python_loop_over_compiled"] = float(np.median(stepped / nmpc))
    if ("grf", "mujoco") in times:
        stepped = np.array(times[("grf", "mujoco")])
        out["zero_action_mj_step_ms_per_step"] = float(1e3 * np.median(stepped))
        out["mj_step_over_compiled"] = float(np.median(stepped / zero))
    return out


def env_table(r: dict) -> str:
    """The results README's table of ``bench env``: steps/s and ms a step with the NMPC in
    the loop and with a zero ``"grf"`` action, and their ratio."""
    name = r["env_id"].split("/")[-1]
    return "\n".join(
        [
            f"| {name} (one core) | env steps/s | ms per step |",
            "|---|---|---|",
            f"| NMPC in the loop (`residual`, zero action; the compiled NMPC) | "
            f"{r['nmpc_steps_per_s']:.0f} | {r['nmpc_ms_per_step']:.2f} |",
            f"| zero action (`grf`, no NMPC) | {r['zero_action_steps_per_s']:.0f} | "
            f"{r['zero_action_ms_per_step']:.2f} |",
            f"| ratio | | {r['cost_ratio']:.2f} × |",
        ]
    )


def format_bench_env(r: dict) -> str:
    text = (
        f"{r['env_id']}, {r['steps']} steps each, medians of {r['repeats']} interleaved chunks\n"
        f"  NMPC in the loop: {r['nmpc_steps_per_s']:7.1f} steps/s "
        f"({r['nmpc_ms_per_step']:.2f} ms)\n"
        f"  zero action:      {r['zero_action_steps_per_s']:7.1f} steps/s "
        f"({r['zero_action_ms_per_step']:.2f} ms)\n"
        f"  ratio (NMPC / zero action): {r['cost_ratio']:.2f}"
    )
    if "machine_spin_s" in r:
        text += "\n  " + spin_note(r["machine_spin_s"])
    if "nmpc_python_loop_ms_per_step" in r:
        text += (
            f"\n  NMPC, MuJoCo stepped from Python: {r['nmpc_python_loop_ms_per_step']:.2f} ms "
            f"({r['python_loop_over_compiled']:.2f}x the compiled period's step)"
        )
    if "zero_action_mj_step_ms_per_step" in r:
        text += (
            f"\n  zero action, period by mj_step: {r['zero_action_mj_step_ms_per_step']:.2f} ms "
            f"({r['mj_step_over_compiled']:.2f}x the compiled period's step)"
        )
    return text


def bench_threads(
    robot: str = "quintaped", seconds: float = 5.0, seed: int = 0, progress: bool = True
) -> dict:
    """NMPC solve times with the library's one-BLAS-thread guard and without it.

    Run it *without* ``OMP_NUM_THREADS``: the process keeps its BLAS default (one thread per
    core), which is what a user gets. "guarded" is the library as shipped; "unguarded" swaps
    the guard for a no-op, which is what every solve cost before the guard existed.
    """
    import contextlib

    from so3loco.controller.mpc import nmpc as nmpc_module
    from so3loco.controller.mpc.threads import blas_threads

    if robot not in _ROBOT_IDS:
        raise ValueError(f"unknown robot {robot!r}; valid robots: {sorted(_ROBOT_IDS)}")
    problems = record_problems(_ROBOT_IDS[robot], None, 0.3, 0.0, seconds, seed)
    u = gym.make(resolve_env_id(_ROBOT_IDS[robot])).unwrapped
    guard = nmpc_module.one_blas_thread
    rows = {}
    try:
        for label, ctx in (("guarded", guard), ("unguarded", contextlib.nullcontext())):
            nmpc_module.one_blas_thread = ctx
            rows[label] = _time_solves(
                "nmpc", "condensed", "daqp", NMPCConfig(), u.robot, problems, progress
            )
    finally:
        nmpc_module.one_blas_thread = guard
    return {
        "robot": robot,
        "steps": len(problems),
        "blas_threads_outside_solves": blas_threads(),
        "guarded_p50_ms": rows["guarded"]["p50_ms"],
        "unguarded_p50_ms": rows["unguarded"]["p50_ms"],
        "speedup": rows["unguarded"]["p50_ms"] / rows["guarded"]["p50_ms"],
        "results": rows,
    }


def format_bench_threads(r: dict) -> str:
    threads = ", ".join(f"{n}" for n in r["blas_threads_outside_solves"].values())
    return (
        f"{r['robot']} NMPC, {r['steps']} recorded problems, BLAS threads outside solves: "
        f"{threads}\n"
        f"  one BLAS thread inside solves (shipped): p50 {r['guarded_p50_ms']:.2f} ms\n"
        f"  process default threads (no guard):      p50 {r['unguarded_p50_ms']:.2f} ms\n"
        f"  ratio: {r['speedup']:.1f}x"
    )


def threads_table(runs: list[dict]) -> str:
    """The results README's table of ``bench threads``: a process at its default BLAS threads,
    then one pinned to one thread, each its guarded and unguarded solve."""
    lines = [
        "| process | BLAS threads outside the solves | one thread inside each solve (shipped), "
        "p50 | the process's threads (no guard), p50 | no guard / guard |",
        "|---|---|---|---|---|",
    ]
    for name, r in zip(("default threads", "`OMP_NUM_THREADS=1`, one core"), runs, strict=True):
        threads = ", ".join(str(n) for n in r["blas_threads_outside_solves"].values())
        lines.append(
            f"| {name} | {threads} | {r['guarded_p50_ms']:.2f} ms | "
            f"{r['unguarded_p50_ms']:.2f} ms | {r['speedup']:.2f}× |"
        )
    return "\n".join(lines)


COMPILED_CASES = (
    ("quadruped", "trot", 1.5, 100.0),
    ("quadruped", "pace", 1.5, 100.0),
    ("quadruped", "bound", 1.5, 100.0),
    ("quadruped", "gallop", 1.5, 100.0),
    ("quadruped", "stand", 0.0, 100.0),
    ("monopod", None, 0.5, 0.0),
    ("biped", None, 0.6, 0.0),
    ("tripod", None, 0.5, 0.0),
    ("quintaped", None, 0.6, 0.0),
)
"""(robot, gait, speed, push) of ``so3loco bench compiled``: the README's gaits at top speed."""


def bench_compiled(seconds: float = 10.0, seed: int = 0, progress: bool = True) -> list[dict]:
    """The NMPC with DAQP's C solver inside its compiled loop, beside the same loop handing
    each QP to DAQP in Python (what any other back-end object costs), case by case.

    Each row: p50/p99 of both (one solve before timing, then a reset), the ratio of the
    medians, the largest force difference (N) and the steps whose iterations or status differ.
    """
    rows = []
    for robot, gait, speed, push in COMPILED_CASES:
        env_id = _ROBOT_IDS[robot]
        problems = record_problems(env_id, gait, speed, push, seconds, seed)
        u = gym.make(resolve_env_id(env_id), gait=gait).unwrapped
        ref = make_controller("nmpc", u.robot)
        ref.qp_from_python = True
        fast = make_controller("nmpc", u.robot)
        for c in (ref, fast):
            _warm_up(c, u.gait, problems)
        t_ref, t_fast, diff, mismatch = [], [], 0.0, 0
        for state, problem in tqdm(problems, desc=f"{robot} {gait}", disable=not progress):
            t0 = time.perf_counter()
            a = ref.solve(state, problem)
            t1 = time.perf_counter()
            b = fast.solve(state, problem)
            t2 = time.perf_counter()
            t_ref.append(1e3 * (t1 - t0))
            t_fast.append(1e3 * (t2 - t1))
            diff = max(diff, float(np.max(np.abs(a.forces - b.forces))))
            mismatch += (a.iterations, a.status) != (b.iterations, b.status)
        rows.append(
            {
                "robot": robot,
                "gait": gait or u.gait.name,
                "steps": len(problems),
                "python_qp_p50_ms": float(np.percentile(t_ref, 50)),
                "python_qp_p99_ms": float(np.percentile(t_ref, 99)),
                "compiled_p50_ms": float(np.percentile(t_fast, 50)),
                "compiled_p99_ms": float(np.percentile(t_fast, 99)),
                "ratio_p50": float(np.percentile(t_ref, 50) / np.percentile(t_fast, 50)),
                "max_force_diff_n": diff,
                "iteration_or_status_mismatches": int(mismatch),
            }
        )
    return rows


def format_compiled(rows: list[dict]) -> str:
    lines = [
        "| robot | gait | QP from Python p50 / p99 (ms) | QP in the compiled loop p50 / p99 "
        "(ms) | × p50 | max ΔF (N) | iteration/status mismatches |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['robot']} | {r['gait']} | {r['python_qp_p50_ms']:.3f} / "
            f"{r['python_qp_p99_ms']:.3f} | {r['compiled_p50_ms']:.3f} / "
            f"{r['compiled_p99_ms']:.3f} | {r['ratio_p50']:.1f} "
            f"| {r['max_force_diff_n']:.1e} | {r['iteration_or_status_mismatches']} |"
        )
    return "\n".join(lines)
