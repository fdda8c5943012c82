"""Expert rollouts as a Minari dataset (``so3loco rollout ... --dataset NAME``).

The env runs in ``"grf"`` mode acting with the NMPC's own label, so the recorded actions are
the expert's in the action space students learn. Each step's info holds the NMPC statistics
(``mpc_solve_ms``, ``mpc_iterations``, ``mpc_fallback``). One pass gives both the dataset
and the rollout's metrics. Writing is atomic: the dataset is built under a staging folder
beside its final place and renamed into place, so an interrupted run leaves nothing that
loads; the name's lock (:func:`~so3loco.train.rundir.claim_name`) keeps a second writer out
and clears the staging folders a killed writer left.
"""

from __future__ import annotations

import errno
import os
import re
import shutil
import tempfile
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np

from .episodes import ExpertJob, run_episodes
from .io import FileProblem
from .rollout import Task
from .rundir import InUse, claim_name

__all__ = ["record_dataset", "datasets_root", "load_dataset_arrays", "TransitionRecorder"]


def _flat(info: dict) -> dict:
    """Fixed info keys every step, as Minari needs: the expert's solve of the next action."""
    mpc = info.get("expert_mpc", {})
    return {
        "mpc_solve_ms": float(mpc.get("solve_ms", np.nan)),
        "mpc_iterations": int(mpc.get("iterations", 0)),
        "mpc_fallback": int(bool(mpc.get("fallback", False))),
    }


def datasets_root() -> Path:
    from minari.storage.datasets_root_dir import get_dataset_path

    return Path(get_dataset_path())


class TransitionRecorder(gym.Wrapper):
    """Records every episode's transitions as Minari ``EpisodeBuffer``s while it runs.

    Meant for an actor that takes the expert's label (``info["expert_action"]``): each step's
    ``info["mpc"]`` is set to the statistics of the label offered before it (the solve that
    acted), so the rollout metrics read as in ``"residual"`` mode.
    """

    def __init__(self, env):
        super().__init__(env)
        self.buffers: list = []
        self._episode = None
        self._label_stats = None

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._episode = dict(
            seed=seed, observations=[obs], actions=[], rewards=[], terminations=[], truncations=[]
        )
        self._episode["infos"] = {k: [v] for k, v in _flat(info).items()}
        self._label_stats = info.get("expert_mpc")
        return obs, info

    def step(self, action):
        obs, reward, term, trunc, info = self.env.step(action)
        if self._label_stats is not None:
            info["mpc"] = self._label_stats
        self._label_stats = info.get("expert_mpc")
        ep = self._episode
        ep["observations"].append(obs)
        ep["actions"].append(np.asarray(action, dtype=np.float32))
        ep["rewards"].append(float(reward))
        ep["terminations"].append(bool(term))
        ep["truncations"].append(bool(trunc))
        for k, v in _flat(info).items():
            ep["infos"][k].append(v)
        if term or trunc:
            self._close_episode()
        return obs, reward, term, trunc, info

    def _close_episode(self) -> None:
        from minari.data_collector.episode_buffer import EpisodeBuffer

        ep, self._episode = self._episode, None
        self.buffers.append(
            EpisodeBuffer(
                id=len(self.buffers),
                seed=ep["seed"],
                observations=np.array(ep["observations"]),
                actions=np.array(ep["actions"]),
                rewards=ep["rewards"],
                terminations=ep["terminations"],
                truncations=ep["truncations"],
                infos={k: np.array(v) for k, v in ep["infos"].items()},
            )
        )


def episode_nbytes(buffers) -> int:
    """The recorded arrays' size (bytes): about what the dataset takes on disk."""
    total = 0
    for b in buffers:
        total += b.observations.nbytes + b.actions.nbytes + 8 * 3 * len(b.rewards)
        total += sum(v.nbytes for v in b.infos.values())
    return total


def _check_space(root: Path, needed: int) -> None:
    free = shutil.disk_usage(root).free
    if free < 2 * needed + (16 << 20):
        raise OSError(
            errno.ENOSPC,
            f"the dataset needs about {needed / 2**20:.1f} MiB (twice that while it is written) "
            f"and {free / 2**20:.1f} MiB are free",
            str(root),
        )


DATASET_ID = re.compile(
    r"(?:(?P<namespace>[A-Za-z0-9_][A-Za-z0-9_-]*(?:/[A-Za-z0-9_][A-Za-z0-9_-]*)*)/)?"
    r"[A-Za-z0-9_][A-Za-z0-9_-]*-v[0-9]+"
)
"""A Minari dataset id, ``namespace/name-vN``: relative, no ``..``, a folder under the root
(Minari also wants a namespace of two characters or more)."""


def check_dataset_id(name) -> str:
    """``name`` if it is a dataset id (:data:`DATASET_ID`), else ``ValueError`` naming it:
    checked before anything is run or written (``../../escape-v0`` ran its episodes and
    wrote a lock outside the datasets' root before Minari refused it; ``t/a-v0`` ran its
    episodes before Minari found its namespace too short)."""
    match = DATASET_ID.fullmatch(name) if isinstance(name, str) else None
    if match is None or len(match["namespace"] or "xx") < 2:
        raise ValueError(
            f"expected a dataset id like so3loco/trot-v0 (letters, digits, _, - and /, a "
            f"namespace of two characters or more, then -v and a version), got {name!r}"
        )
    return name


def record_dataset(
    name: str,
    env_id: str,
    gait=None,
    speed=None,
    push=None,
    episodes=1,
    seconds=10.0,
    seed=0,
    progress=True,
    env_kwargs: dict | None = None,
    overwrite: bool = False,
    video_frames: list | None = None,
    ray: str | None = None,
):
    """Record ``episodes`` expert episodes as Minari dataset ``name``, in one pass.

    Returns ``(folder, logs, wall)``: the dataset's folder and the episode logs and stepping
    time of :func:`~so3loco.train.episodes.run_episodes`, from which the rollout's metrics
    come (the episodes are not run twice); ``ray`` runs them as Ray tasks, and the driver
    assembles the dataset in seed order. The name is claimed first (a lock beside it; an existing
    dataset is refused unless ``overwrite``). The dataset is written under a staging folder
    and renamed into place; a full disk is an ``OSError`` (ENOSPC) raised before writing
    when the free space is visibly short, and leaves nothing behind either way.
    """
    import minari

    check_dataset_id(name)
    root = datasets_root()
    final = root / name
    with claim_name(root, name, f"Minari dataset {name!r}"):
        if final.exists() and not overwrite:
            raise InUse(
                f"dataset {name!r} already exists at {final}; pass --overwrite to replace it, "
                f"or pick another name"
            )
        task = Task(env_id, gait, speed, push, seconds, tuple((env_kwargs or {}).items()))
        job = ExpertJob(task, TransitionRecorder)
        seeds = list(range(seed, seed + episodes))
        logs, buffers, wall = run_episodes(job, seeds, ray, progress, video_frames)
        _check_space(root, episode_nbytes(buffers))
        spec_env = task.make("grf", expert_labels=True)
        staging = Path(tempfile.mkdtemp(dir=final.parent, prefix=f".{final.name}.staging-"))
        old = os.environ.get("MINARI_DATASETS_PATH")
        os.environ["MINARI_DATASETS_PATH"] = str(staging)
        try:
            with warnings.catch_warnings():  # its advice on permalinks and e-mail addresses
                warnings.filterwarnings("ignore", category=UserWarning, module="minari")
                minari.create_dataset_from_buffers(
                    dataset_id=name,
                    buffer=buffers,
                    env=spec_env.spec,
                    algorithm_name="so3loco NMPC expert",
                    author="so3loco",
                    description=f"NMPC expert on {env_id}",
                    action_space=spec_env.action_space,
                    observation_space=spec_env.observation_space,
                )
            if final.exists():  # overwrite: the old one moves aside, then goes
                os.rename(final, staging / ".replaced")
            os.rename(staging / name, final)
        finally:
            if old is None:
                os.environ.pop("MINARI_DATASETS_PATH", None)
            else:
                os.environ["MINARI_DATASETS_PATH"] = old
            shutil.rmtree(staging, ignore_errors=True)
            spec_env.close()
    return final, logs, wall


def load_dataset_arrays(name: str, env_id: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """All (observation, action) pairs of a recorded dataset; with ``env_id``, ``ValueError``
    unless the dataset was recorded on that id (an SRB id's and its articulated twin's
    observations have one shape: the shapes cannot tell them apart)."""
    import minari

    if not (datasets_root() / name).is_dir():
        raise ValueError(
            f"no Minari dataset {name!r} under {datasets_root()}; record one with "
            f"`so3loco rollout ENV --dataset {name}`"
        )
    obs, acts = [], []
    try:
        data = minari.load_dataset(name)
        recorded = getattr(data.env_spec, "id", None)
        if env_id is not None and recorded is not None and recorded != env_id:
            raise ValueError(
                f"dataset {name!r} was recorded on {recorded}, not {env_id}: train "
                f"on {recorded.split('/')[-1]}, or record {env_id} with `so3loco "
                f"rollout {env_id.split('/')[-1]} --dataset NAME`"
            )
        for ep in data.iterate_episodes():
            obs.append(ep.observations[:-1])
            acts.append(ep.actions)
    except ValueError:
        raise
    except Exception as exc:  # h5py, json and Minari raise many kinds for a damaged dataset
        raise FileProblem(
            f"Minari dataset {name!r} at {datasets_root() / name} does not load (damaged or not "
            f"written by so3loco): {type(exc).__name__}: {exc}"
        ) from None
    if not obs:
        raise FileProblem(f"Minari dataset {name!r} at {datasets_root() / name} has no episodes")
    return np.concatenate(obs), np.concatenate(acts)
