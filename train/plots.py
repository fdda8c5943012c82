"""Learning curves as a PNG (``so3loco plot-learning``): RL runs' tensorboard scalars and
DAgger's per-round rollout returns, side by side."""

from __future__ import annotations

import glob
import json
from pathlib import Path

from .io import atomic_write

__all__ = ["plot_learning", "steps_to_return"]


def _scalars(run: Path, tag: str) -> tuple[list[int], list[float]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    files = sorted(glob.glob(str(run / "tb" / "*" / "events*")))
    if not files:
        raise ValueError(f"no tensorboard events under {run / 'tb'}")
    ea = EventAccumulator(files[-1])
    ea.Reload()
    events = ea.Scalars(tag)
    return [e.step for e in events], [e.value for e in events]


def steps_to_return(run: str | Path, threshold: float) -> int | None:
    """The first environment step at which a run's training return (SB3's rolling
    ``rollout/ep_rew_mean``) reaches ``threshold``; None if it never does."""
    steps, ret = _scalars(Path(run), "rollout/ep_rew_mean")
    return next((s for s, r in zip(steps, ret, strict=True) if r >= threshold), None)


def plot_learning(rl_runs: list[str], dagger_runs: list[str], out: str | Path) -> Path:
    """Episode return and length against environment steps (RL) and DAgger rounds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = 2 + bool(dagger_runs)
    fig, axes = plt.subplots(1, panels, figsize=(4.7 * panels, 4), constrained_layout=True)
    for run in map(Path, rl_runs):
        label = run.name
        steps, ret = _scalars(run, "rollout/ep_rew_mean")
        axes[0].plot(steps, ret, label=label)
        steps, length = _scalars(run, "rollout/ep_len_mean")
        axes[1].plot(steps, length, label=label)
    axes[0].set(xlabel="environment steps", ylabel="episode return", title="RL: return")
    axes[1].set(
        xlabel="environment steps",
        ylabel="episode length (steps)",
        title="RL: episode length (400 = no fall)",
    )
    for run in map(Path, dagger_runs):
        hist = json.loads((run / "train.json").read_text())["history"]
        axes[2].plot(
            [h["samples"] for h in hist], [h["rollout_return"] for h in hist], "o-", label=run.name
        )
    if dagger_runs:
        axes[2].set(
            xlabel="labelled samples",
            ylabel="rollout return (round 0: the expert)",
            title="DAgger rounds",
        )
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    return atomic_write(Path(out), lambda tmp: fig.savefig(tmp, dpi=100, format="png"))
