"""``so3loco bench ray``: expert-label throughput here and on a local Ray with 1, 2, ... workers.

A label is one NMPC solve on a visited state: the dataset job (``ExpertJob(record=True)``,
``"grf"`` mode acting with the label) makes one per env step, as a DAgger labelling round
does. For each worker count a fresh local Ray runtime gets ``num_cpus`` = the count; one
three warm-up episodes per worker (imports, the compiled NMPC's cache) run first, then the timed
episodes, one Ray task each, ``repeats`` times; the rate is labels over the driver's wall
time, the median of the repeats. The in-process
rate (no Ray) is measured in the same run. The cluster estimate multiplies the one-worker
rate (labels per core and second) by cores per node, nodes and 3600: an upper bound that
assumes the per-core rate holds and the driver keeps up.
"""

from __future__ import annotations

import time

import numpy as np

from .episodes import ExpertJob, run_episodes, run_job

__all__ = ["bench_ray", "format_bench_ray"]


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

    job = ExpertJob(env_id, speed=1.0, push=80.0, seconds=seconds, record=True)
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
                ExpertJob(env_id, speed=1.0, seconds=2.0, record=True), warm, "local", False
            )
            rates = []
            for _ in range(repeats):
                logs, _, wall = run_episodes(job, seeds, "local", progress)
                rates.append(sum(lg.steps for lg in logs) / wall)
        finally:
            ray.shutdown()
        rows.append(
            {
                "workers": n,
                "labels": sum(lg.steps for lg in logs),
                "labels_per_s_runs": rates,
                "labels_per_s": float(np.median(rates)),
            }
        )
    per_core = rows[0]["labels_per_s"] / rows[0]["workers"]
    return {
        "env_id": env_id,
        "episodes": episodes,
        "seconds": seconds,
        "repeats": repeats,
        "in_process_labels_per_s": here,
        "rows": rows,
        "speedup": {r["workers"]: r["labels_per_s"] / rows[0]["labels_per_s"] for r in rows},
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
        f"{'workers':>8} {'labels/s':>10} {'speed-up':>9}",
    ]
    for row in r["rows"]:
        s = r["speedup"][row["workers"]]
        lines.append(f"{row['workers']:>8} {row['labels_per_s']:>10.0f} {s:>8.2f}x")
    c = r["cluster_estimate"]
    lines.append(
        f"cluster estimate ({c['cores_per_node']} cores/node at {c['labels_per_core_s']:.0f} "
        f"labels/core/s): "
        + ", ".join(f"{n} nodes {v / 1e6:.1f} M/h" for n, v in c["labels_per_hour"].items())
    )
    return "\n".join(lines)
