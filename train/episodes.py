"""Seeded episodes as one pure function, with two runners: here and on Ray.

A job is a task and who acts in it: :class:`ExpertJob` (the NMPC, or its labels when
recording a dataset) or :class:`PolicyJob` (a trained policy, loaded from its files).
:func:`run_job` rolls out a job for a list of seeds in one env (reset per seed): the same
function is the local path and the body of each Ray task, so both give the same episodes
for the same seeds (a reset env behaves bit for bit like a fresh one).
:func:`run_episodes` runs the seeds here, or as one Ray task per seed (``ray=``
``"local"`` starts Ray on this machine, ``"auto"`` joins the running cluster, anything else
is a cluster address) with a progress bar as results come back in any order, then puts
them in seed order. A task whose worker dies is retried by Ray (``max_retries``): it is a
pure function of its seed, so a retry gives the same episode and none is counted twice.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, replace

import numpy as np
from tqdm import tqdm

from .rollout import EpisodeLog, Task, resolve_env_id, run_policy

__all__ = [
    "run_expert",
    "ExpertJob",
    "PolicyJob",
    "run_job",
    "run_episodes",
    "map_seeds",
    "connect_ray",
    "RAY_RETRIES",
]

RAY_RETRIES = 3
"""How often Ray reruns an episode whose worker died."""


@dataclass(frozen=True)
class ExpertJob:
    """The expert on a task: the env, and whether to record its transitions (a dataset).

    ``recorder=None``: ``"residual"`` mode with a zero residual (the controller's forces);
    with a ``recorder`` (an env wrapper class with a ``buffers`` list, e.g.
    :class:`~so3loco.train.dataset.TransitionRecorder`): ``"grf"`` mode acting with the
    controller's label, every transition kept by the wrapper.
    """

    task: Task
    recorder: type | None = None

    @property
    def record(self) -> bool:
        """Whether the job keeps its transitions."""
        return self.recorder is not None

    def make(self, render: bool = False):
        """The env of this job (wrapped in the recorder when there is one) and its actor."""
        extra = {"render_mode": "rgb_array"} if render else {}
        if self.recorder is not None:
            env = self.task.make("grf", expert_labels=True, **extra)
            return self.recorder(env), lambda obs, info: info["expert_action"]
        env = self.task.make("residual", **extra)
        zero = np.zeros(env.action_space.shape, dtype=np.float32)
        return env, lambda obs, info: zero


@dataclass(frozen=True)
class PolicyJob:
    """A trained policy on a task: a student file (``train bc|dagger``, ``"grf"`` mode) or a
    residual run folder (``train residual``, its own mode), loaded where the job runs by
    ``loader(policy, env_id, gait, speed, push, seconds, env_kwargs) -> (env, act, _)``
    (:func:`~so3loco.train.evaluate.load_policy`)."""

    policy: str
    """The policy's path, as the process running the job reads it."""
    task: Task
    loader: object

    def make(self, render: bool = False):
        """The env of this job and the policy's ``act(obs, info)``."""
        t = self.task
        kwargs = dict(t.env_kwargs)
        if render:
            kwargs["render_mode"] = "rgb_array"
        env, act, _ = self.loader(self.policy, t.env_id, t.gait, t.speed, t.push, t.seconds, kwargs)
        return env, act


def run_job(
    job: ExpertJob | PolicyJob,
    seeds: list[int],
    progress: bool = False,
    video_frames: list | None = None,
) -> tuple[list[EpisodeLog], list, float]:
    """Roll out ``job`` for each seed in ``seeds`` (consecutive or not), in one env.

    Returns the episode logs, the recorded episode buffers (empty unless ``job.record``) and
    the wall time spent stepping (s). ``video_frames``: the first episode's frames.
    """
    env, act = job.make(render=video_frames is not None)
    desc = resolve_env_id(job.task.env_id).split("/")[-1]
    seeds = [int(s) for s in seeds]
    if seeds == list(range(seeds[0], seeds[0] + len(seeds))):  # one bar over all of them
        logs, wall, _ = run_policy(env, act, len(seeds), seeds[0], video_frames, progress, desc)
    else:
        logs, wall = [], 0.0
        for i, seed in enumerate(seeds):
            frames = video_frames if i == 0 else None
            log, w, _ = run_policy(env, act, 1, seed, frames, progress, desc=desc)
            logs += log
            wall += w
    buffers = list(getattr(env, "buffers", []))
    env.close()
    return logs, buffers, wall


def connect_ray(address: str):
    """``ray.init`` for ``"local"`` (this machine's cores), ``"auto"`` or a cluster address."""
    from .extras import require_extra

    require_extra("ray", "--ray")
    import ray

    if not ray.is_initialized():
        if address == "local":
            ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
        else:
            try:
                ray.init(address=address, log_to_driver=False)
            except (ConnectionError, TimeoutError, RuntimeError) as exc:  # Ray's 60-line traces
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
                raise ValueError(
                    f"--ray {address}: no Ray cluster answered there ({type(exc).__name__}: "
                    f"{first}); give a running cluster's address, 'auto', or 'local'"
                ) from None
    return ray


def run_seed(job, seed: int):
    """:func:`run_job` for one seed (the body of a Ray task)."""
    return run_job(job, [seed])


def map_seeds(fn, args: tuple, seeds, ray: str, progress: bool = True, desc: str = "episodes"):
    """``[fn(*args, seed) for seed in seeds]`` as one Ray task per seed, in seed order.

    ``fn`` must be a pure function of its arguments (a retried task gives the same result).
    Results stream back in any order, with a progress bar.
    """
    ray_module = connect_ray(ray)
    task = ray_module.remote(max_retries=RAY_RETRIES, retry_exceptions=False)(fn)
    shared = [ray_module.put(a) for a in args]  # sent to the object store once, not per task
    pending = {task.remote(*shared, seed): seed for seed in seeds}
    results = {}
    with tqdm(total=len(pending), desc=f"{desc} (ray)", disable=not progress) as bar:
        while pending:
            done, _ = ray_module.wait(list(pending), num_returns=1)
            for ref in done:
                results[pending.pop(ref)] = ray_module.get(ref)
                bar.update(1)
    return [results[s] for s in seeds]


def run_episodes(
    job: ExpertJob | PolicyJob,
    seeds: list[int],
    ray: str | None = None,
    progress: bool = True,
    video_frames: list | None = None,
) -> tuple[list[EpisodeLog], list, float]:
    """:func:`run_job` over ``seeds`` here (``ray=None``) or one Ray task per seed.

    Returns logs and buffers in seed order, and the wall time: of stepping here, or of the
    whole Ray run as the driver saw it (so steps / wall is the cluster's throughput). The
    recorded buffers get ids 0, 1, ... in seed order.
    """
    if ray is None:
        logs, buffers, wall = run_job(job, list(seeds), progress, video_frames)
    else:
        if video_frames is not None:
            raise ValueError("a video is rendered in this process: record it without --ray")
        t0 = time.perf_counter()
        results = map_seeds(run_seed, (job,), seeds, ray, progress)
        wall = time.perf_counter() - t0
        logs = [r[0][0] for r in results]
        buffers = [b for r in results for b in r[1]]
    return logs, [replace(b, id=i) for i, b in enumerate(buffers)], wall


def run_expert(
    env_id: str,
    gait: str | None = None,
    speed: float | None = None,
    push: float | None = None,
    episodes: int = 1,
    seconds: float = 10.0,
    seed: int = 0,
    video_frames: list | None = None,
    progress: bool = True,
    env_kwargs: dict | None = None,
    ray: str | None = None,
) -> tuple[list[EpisodeLog], float]:
    """Roll out the NMPC expert; returns the episode logs and the wall time (s) spent stepping.

    The expert is the env's NMPC: ``"residual"`` mode with a zero residual. ``ray``: run the
    episodes as Ray tasks (:func:`run_episodes`).
    """
    if not seconds > 0:
        raise ValueError(f"need seconds > 0, got {seconds}")
    if episodes < 1:
        raise ValueError(f"need episodes >= 1, got {episodes}")
    job = ExpertJob(Task(env_id, gait, speed, push, seconds, tuple((env_kwargs or {}).items())))
    seeds = list(range(seed, seed + episodes))
    logs, _, wall = run_episodes(job, seeds, ray, progress, video_frames)
    return logs, wall
