"""``so3loco bench ray``: expert-label throughput here and on a local Ray with 1, 2, ... workers.

A label is one NMPC solve on a visited state: the dataset job (``ExpertJob`` with a recorder,
``"grf"`` mode acting with the label) makes one per env step, as a DAgger labelling round
does. For each worker count a fresh local Ray runtime gets ``num_cpus`` = the count; one
three warm-up episodes per worker (imports, the compiled NMPC's cache) run first, then the timed
episodes, one Ray task each, ``repeats`` times; the rate is labels over the driver's wall
time, the median of the repeats. The in-process
rate (no Ray) is measured in the same run. The cluster estimate multiplies the one-worker
rate (labels per core and second) by cores per node, nodes and 3600: an upper bound that
assumes the per-core rate holds and the driver keeps up.

The same runtime then times DAgger's own labelling task (:func:`~so3loco.train.dagger.
label_episode`, one Ray task per episode, as ``train dagger --ray`` runs a round) on the same
seeds, with the expert acting (round 0); a later round's student costs one small MLP forward
per step more. ``machine_parallel_capacity`` is the control: how much more work the machine
did in that many processes at once than in one (:mod:`so3loco.train.machine`), before
and after the run.
"""

from __future__ import annotations

import time

import numpy as np

from .dagger import LabelJob, label_episode
from .dataset import TransitionRecorder
from .episodes import ExpertJob, map_seeds, run_episodes, run_job
from .rollout import Task

__all__ = ["bench_ray", "format_bench_ray", "ray_table"]


def bench_ray(
    env_id: str = "QuadrupedSRB-v0",
    workers: tuple[int, ...] = (1, 2),
    episodes: int = 8,
    seconds: float = 5.0,
    seed: int = 0,
    cores_per_node: int = 2,
    progress: bool = True,
    repeats: int = 3,
) -> dict:
    import ray

    from .machine import parallel_capacity

    capacity_before = parallel_capacity(max(workers))
    task = Task(env_id, speed=1.0, push=80.0, seconds=seconds)
    job = ExpertJob(task, TransitionRecorder)
    label_job = LabelJob(task, (64, 64))
    seeds = list(range(seed, seed + episodes))
    run_job(job, [10**6], progress=False)  # this process's own warm-up
    t0 = time.perf_counter()
    logs, _, wall = run_job(job, seeds, progress=progress)
    here = sum(lg.steps for lg in logs) / (time.perf_counter() - t0)
    rows = []
    for n in workers:
        ray.init(num_cpus=n, include_dashboard=False, log_to_driver=False)
        try:
            # every worker started and warm: more warm-up tasks than workers, long enough
            # that they overlap
            warm = list(range(10**6, 10**6 + 3 * n))
            run_episodes(
                ExpertJob(Task(env_id, speed=1.0, seconds=2.0), TransitionRecorder),
                warm,
                "local",
                False,
            )
            rates, dagger_rates = [], []
            for _ in range(repeats):
                logs, _, wall = run_episodes(job, seeds, "local", progress)
                rates.append(sum(lg.steps for lg in logs) / wall)
                t0 = time.perf_counter()
                labelled = map_seeds(label_episode, (label_job, None), seeds, "local", progress)
                dagger_rates.append(sum(len(ep[1]) for ep in labelled) / (time.perf_counter() - t0))
        finally:
            ray.shutdown()
        rows.append(
            {
                "workers": n,
                "labels": sum(lg.steps for lg in logs),
                "labels_per_s_runs": rates,
                "labels_per_s": float(np.median(rates)),
                "dagger_labels_per_s_runs": dagger_rates,
                "dagger_labels_per_s": float(np.median(dagger_rates)),
            }
        )
    per_core = rows[0]["labels_per_s"] / rows[0]["workers"]
    return {
        "machine_parallel_capacity": [capacity_before, parallel_capacity(max(workers))],
        "env_id": env_id,
        "episodes": episodes,
        "seconds": seconds,
        "repeats": repeats,
        "in_process_labels_per_s": here,
        "rows": rows,
        "speedup": {r["workers"]: r["labels_per_s"] / rows[0]["labels_per_s"] for r in rows},
        "dagger_speedup": {
            r["workers"]: r["dagger_labels_per_s"] / rows[0]["dagger_labels_per_s"] for r in rows
        },
        "cluster_estimate": {
            "cores_per_node": cores_per_node,
            "labels_per_core_s": per_core,
            "labels_per_hour": {
                nodes: per_core * cores_per_node * nodes * 3600 for nodes in (1, 10, 100)
            },
        },
    }


def format_bench_ray(r: dict) -> str:
    lines = [
        f"{r['env_id']}: {r['episodes']} episodes of {r['seconds']} s, one label per env step",
        f"in this process (no Ray): {r['in_process_labels_per_s']:.0f} labels/s",
        f"(the machine ran {r['machine_parallel_capacity'][0]:.2f}x / "
        f"{r['machine_parallel_capacity'][1]:.2f}x one process's work, before / after, in "
        f"{max(row['workers'] for row in r['rows'])} processes at once)",
        f"{'workers':>8} {'labels/s':>10} {'speed-up':>9} {'DAgger labels/s':>16} {'speed-up':>9}",
    ]
    for row in r["rows"]:
        w = row["workers"]
        lines.append(
            f"{w:>8} {row['labels_per_s']:>10.0f} {r['speedup'][w]:>8.2f}x "
            f"{row['dagger_labels_per_s']:>16.0f} {r['dagger_speedup'][w]:>8.2f}x"
        )
    c = r["cluster_estimate"]
    lines.append(
        f"cluster estimate ({c['cores_per_node']} cores/node at {c['labels_per_core_s']:.0f} "
        f"labels/core/s): "
        + ", ".join(f"{n} nodes {v / 1e6:.1f} M/h" for n, v in c["labels_per_hour"].items())
    )
    return "\n".join(lines)


def ray_table(r: dict) -> str:
    """The docs' table of one run: labels/s in this process, then per worker count, with the
    speed-ups over one worker (JSON keys are strings once the run is read back)."""
    lines = [
        "| | labels / s (dataset job) | speed-up | DAgger labels / s | speed-up |",
        "|---|---|---|---|---|",
        f"| this process, no Ray | {r['in_process_labels_per_s']:.0f} | — | — | — |",
    ]
    for row in r["rows"]:
        w = row["workers"]
        speedup, dagger = r["speedup"][str(w)], r["dagger_speedup"][str(w)]
        lines.append(
            f"| Ray, {w} worker{'s' if w > 1 else ''} | {row['labels_per_s']:.0f} "
            f"| {speedup:.2f}× | {row['dagger_labels_per_s']:.0f} | {dagger:.2f}× |"
        )
    return "\n".join(lines)
