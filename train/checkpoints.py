"""Checkpoints of a residual RL run that a killed run can resume from.

A checkpoint is a folder ``checkpoints/step_NNNNNNNNN`` holding ``model.zip``,
``vecnormalize.pkl`` and, for SAC, ``replay_buffer.pkl`` (only in the newest checkpoint: the
buffer is large). It is built under a staging name and renamed into place when complete, so
every ``step_*`` folder is whole: :func:`latest_checkpoint` can trust any it finds.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from .io import atomic_folder

__all__ = ["checkpoint_callback", "latest_checkpoint", "save_checkpoint", "REPLAY_BUFFER"]

REPLAY_BUFFER = "replay_buffer.pkl"


def _name(timesteps: int) -> str:
    return f"step_{timesteps:09d}"


def latest_checkpoint(folder: Path) -> Path | None:
    """The newest complete checkpoint under ``folder`` (None when there is none).

    Staging folders a killed run left (``.step_*.staging-*``) are deleted: call this only
    while holding the run folder's claim.
    """
    if not folder.is_dir():
        return None
    for stale in folder.glob(".step_*.staging-*"):
        shutil.rmtree(stale, ignore_errors=True)
    done = sorted(p for p in folder.glob("step_*") if p.is_dir())
    return done[-1] if done else None


def save_checkpoint(folder: Path, model, venv) -> Path:
    """Write the model, its normalisation and (off-policy) replay buffer as one checkpoint."""
    from .run_files import MODEL, NORMALIZATION

    final = folder / _name(int(model.num_timesteps))
    if final.exists():
        return final
    keep_buffer = hasattr(model, "replay_buffer")
    with atomic_folder(final) as tmp:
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
    """An SB3 callback that saves a checkpoint each time ``every`` more env steps are done."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpoint(BaseCallback):
        def _on_training_start(self) -> None:
            self._done = self.num_timesteps // every

        def _on_step(self) -> bool:
            if self.num_timesteps // every > self._done:
                self._done = self.num_timesteps // every
                save_checkpoint(folder, self.model, self.model.get_vec_normalize_env())
            return True

    return Checkpoint()
