"""Checkpoints of a residual RL run that a killed run can resume from.

A checkpoint is a folder ``checkpoints/step_NNNNNNNNN`` holding ``model.zip``,
``vecnormalize.pkl`` and, for SAC, ``replay_buffer.pkl`` (only in the newest checkpoint: the
buffer is large). It is built under a staging name and renamed into place when complete.
Checkpoints are ordered by their step number (other folders are not checkpoints); one that a
disk or a hand damaged afterwards is skipped when a run resumes (:func:`checkpoints_newest_first`
lists them to try). A checkpoint is taken where a rollout begins, after the previous one's
update: a run resumed from it takes the same steps as one never stopped.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

from .io import atomic_folder

__all__ = [
    "checkpoint_callback",
    "latest_checkpoint",
    "checkpoints_newest_first",
    "save_checkpoint",
    "REPLAY_BUFFER",
]

REPLAY_BUFFER = "replay_buffer.pkl"


def _name(timesteps: int) -> str:
    return f"step_{timesteps:09d}"


_STEP = re.compile(r"step_([0-9]+)")


def checkpoints_newest_first(folder: Path) -> list[Path]:
    """The checkpoints under ``folder``, the highest step number first.

    Staging folders a killed run left (``.step_*.staging-*``) are deleted: call this only
    while holding the run folder's claim.
    """
    if not folder.is_dir():
        return []
    for stale in folder.glob(".step_*.staging-*"):
        shutil.rmtree(stale, ignore_errors=True)
    steps = [
        (int(m.group(1)), p)
        for p in folder.iterdir()
        if p.is_dir() and (m := _STEP.fullmatch(p.name))
    ]
    return [p for _, p in sorted(steps, reverse=True)]


def latest_checkpoint(folder: Path) -> Path | None:
    """The checkpoint with the highest step number under ``folder`` (None when none)."""
    found = checkpoints_newest_first(folder)
    return found[0] if found else None


def save_checkpoint(folder: Path, model, venv) -> Path:
    """Write the model, its normalisation and (off-policy) replay buffer as one checkpoint; a
    checkpoint of the same step there already (one a resume fell back past, perhaps damaged)
    is written anew."""
    from .run_files import MODEL, NORMALIZATION

    final = folder / _name(int(model.num_timesteps))
    keep_buffer = hasattr(model, "replay_buffer")
    with atomic_folder(final, replace=True) as tmp:
        model.save(str(tmp / MODEL))
        venv.save(str(tmp / NORMALIZATION))
        if keep_buffer:
            model.save_replay_buffer(str(tmp / REPLAY_BUFFER))
    if keep_buffer:
        for older in folder.glob("step_*"):
            if older != final:
                (older / REPLAY_BUFFER).unlink(missing_ok=True)
    return final


def checkpoint_callback(folder: Path, every: int):
    """An SB3 callback that saves a checkpoint at the first rollout start after each further
    ``every`` env steps (module docstring)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpoint(BaseCallback):
        def _on_training_start(self) -> None:
            self._done = self.num_timesteps // every

        def _on_rollout_start(self) -> None:
            # the previous rollout's update is done: what a resumed run starts from
            if self.num_timesteps // every > self._done:
                self._done = self.num_timesteps // every
                save_checkpoint(folder, self.model, self.model.get_vec_normalize_env())

        def _on_step(self) -> bool:
            return True

    return Checkpoint()
