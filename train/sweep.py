"""``so3loco sweep``: a Ray Tune grid over residual-training settings, each trial trained with
SB3 and evaluated beside the NMPC on the same seeds.

The grid is every combination of the algorithms, residual scales, payloads (``mass_scale``,
fixed per trial) and training seeds asked for. A trial is :func:`run_trial`: ``train
residual`` into ``out/trials/<name>`` (:func:`~so3loco.train.residual.train_residual`), then
``so3loco eval`` of it (:func:`~so3loco.train.evaluate.evaluate`) with the same env kwargs,
written to ``eval.json`` there. Tune runs the trials as Ray tasks with ``cpus_per_trial``
CPUs each, here (``ray="local"``) or on a cluster; a trial is a pure function of its
settings, so a trial run here gives the same files. At the end the driver writes
``sweep.json`` (every trial's settings and summary) and ``sweep.md`` (a summary table and
the README's learning tables of all the evaluations, :mod:`so3loco.train.report`).
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass
from pathlib import Path

from .io import atomic_write, write_json
from .rundir import claim

__all__ = ["SweepConfig", "trials_of", "run_trial", "sweep", "format_sweep"]


@dataclass(frozen=True)
class SweepConfig:
    """The grid and what every trial shares."""

    env_id: str = "QuadrupedSRB-v0"
    algos: tuple[str, ...] = ("ppo",)
    residual_scales: tuple[float, ...] = (0.2,)
    mass_scales: tuple[float | None, ...] = (None,)
    """Fixed payloads (``mass_scale=(s, s)``); None: the nominal robot."""
    seeds: tuple[int, ...] = (0,)
    timesteps: int = 100_000
    n_envs: int = 2
    speed: float | None = 1.0
    push: float | None = None
    seconds: float = 10.0
    eval_episodes: int = 10
    eval_seed: int = 10_000
    cpus_per_trial: int = 1
    out: str = "runs/sweep"


def _name(algo: str, scale: float, mass: float | None, seed: int) -> str:
    payload = "nominal" if mass is None else f"mass{mass:g}"
    return f"{algo}_scale{scale:g}_{payload}_seed{seed}"


def trials_of(cfg: SweepConfig) -> list[dict]:
    """Every trial's settings, as plain data (what a Ray task receives)."""
    out_root = Path(cfg.out).resolve()  # absolute: Ray's workers start elsewhere
    trials = []
    grid = itertools.product(cfg.algos, cfg.residual_scales, cfg.mass_scales, cfg.seeds)
    for algo, scale, mass, seed in grid:
        env_kwargs = {"residual_scale": float(scale)}
        if mass is not None:
            env_kwargs["mass_scale"] = (float(mass), float(mass))
        name = _name(algo, scale, mass, seed)
        trials.append(
            {
                "name": name,
                "out": str(out_root / "trials" / name),
                "env_id": cfg.env_id,
                "algo": algo,
                "seed": int(seed),
                "env_kwargs": env_kwargs,
                "timesteps": cfg.timesteps,
                "n_envs": cfg.n_envs,
                "speed": cfg.speed,
                "push": cfg.push,
                "seconds": cfg.seconds,
                "eval_episodes": cfg.eval_episodes,
                "eval_seed": cfg.eval_seed,
                "torch_threads": cfg.cpus_per_trial,
            }
        )
    return trials


def run_trial(trial: dict) -> dict:
    """Train and evaluate one trial (``trial`` from :func:`trials_of`); its summary.

    torch runs on ``trial["torch_threads"]`` threads, wherever the trial runs: its float
    reductions, and so the trained policy, then do not depend on the process's defaults.
    """
    from .machine import torch_threads

    with torch_threads(trial["torch_threads"]):
        return _train_and_evaluate(trial)


def _train_and_evaluate(trial: dict) -> dict:
    from .evaluate import evaluate
    from .residual import ResidualConfig, train_residual

    env_kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in trial["env_kwargs"].items()}
    cfg = ResidualConfig(
        env_id=trial["env_id"],
        algo=trial["algo"],
        speed=trial["speed"],
        push=trial["push"],
        seconds=trial["seconds"],
        env_kwargs=tuple(env_kwargs.items()),
        timesteps=trial["timesteps"],
        n_envs=trial["n_envs"],
        workers=1,  # a trial's CPUs are Tune's to hand out
        torch_threads=trial["torch_threads"],
        seed=trial["seed"],
        checkpoint_every=max(trial["timesteps"], 1),
        out=trial["out"],
    )
    train_residual(cfg, progress=False, overwrite=True)
    result = evaluate(
        trial["out"],
        trial["env_id"],
        episodes=trial["eval_episodes"],
        seed=trial["eval_seed"],
        speed=trial["speed"],
        push=trial["push"],
        seconds=trial["seconds"],
        env_kwargs=env_kwargs,
        progress=False,
    )
    write_json(Path(trial["out"]) / "eval.json", result)
    p, e = result["policy"], result["expert"]
    return {
        "return_fraction": result["return_fraction"],
        "falls": p["falls"],
        "expert_falls": e["falls"],
        "rmse_velocity": p["rmse_velocity"],
        "expert_rmse_velocity": e["rmse_velocity"],
        "mean_speed": result["mean_speed"]["policy"],
        "train_wall_s": result["training"]["wall_s"],
        "timesteps": result["training"]["timesteps"],
    }


def _tune_trial(config: dict) -> None:
    from ray import tune

    tune.report(run_trial(config["trial"]))


def sweep(
    cfg: SweepConfig, ray: str = "local", progress: bool = True, overwrite: bool = False
) -> dict:
    """Run the grid on Ray Tune; writes ``sweep.json`` and ``sweep.md`` in ``cfg.out``."""
    from .extras import MissingExtra, require_extra

    require_extra("ray", "so3loco sweep")
    require_extra("train", "so3loco sweep")
    try:
        from ray import tune
    except ImportError as exc:  # Ray core without Tune's own dependencies
        raise MissingExtra(
            f"so3loco sweep needs Ray Tune ({exc}): pip install 'so3loco[ray]'"
        ) from None

    from .episodes import connect_ray

    trials = trials_of(cfg)
    out = Path(cfg.out)
    with claim(out, ("sweep.json", "sweep.md", "trials", "tune"), overwrite=overwrite):
        connect_ray(ray)
        tuner = tune.Tuner(
            tune.with_resources(_tune_trial, {"cpu": cfg.cpus_per_trial}),
            param_space={"trial": tune.grid_search(trials)},
            run_config=tune.RunConfig(
                name="sweep",
                storage_path=str((out / "tune").resolve()),
                verbose=1 if progress else 0,
            ),
        )
        grid = tuner.fit()
        by_name = {}
        for result in grid:
            if result.error is not None:
                raise RuntimeError(f"a sweep trial failed: {result.error}")
            by_name[result.config["trial"]["name"]] = result.metrics
        keys = (
            "return_fraction",
            "falls",
            "expert_falls",
            "rmse_velocity",
            "expert_rmse_velocity",
            "mean_speed",
            "train_wall_s",
            "timesteps",
        )
        rows = [
            {**t, **{k: by_name[t["name"]][k] for k in keys}} for t in trials
        ]  # in grid order, whatever order Tune finished them in
        summary = {"config": asdict(cfg), "trials": rows}
        write_json(out / "sweep.json", summary)
        atomic_write(out / "sweep.md", lambda tmp: Path(tmp).write_text(format_sweep(summary)))
    return summary


def format_sweep(summary: dict) -> str:
    """Markdown: a row per trial, then the learning tables of every evaluation."""
    from .report import learning_tables

    lines = [
        "| trial | algo | residual scale | payload | seed | return vs NMPC | falls (NMPC) | "
        "RMSE v (NMPC) | mean speed | training |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for t in summary["trials"]:
        mass = t["env_kwargs"].get("mass_scale")
        n = t["eval_episodes"]
        lines.append(
            f"| {t['name']} | {t['algo']} | {t['env_kwargs']['residual_scale']:g} | "
            f"{'nominal' if mass is None else f'×{mass[0]:g}'} | {t['seed']} | "
            f"{t['return_fraction']:.3f} | {t['falls']}/{n} ({t['expert_falls']}/{n}) | "
            f"{t['rmse_velocity']:.3f} ({t['expert_rmse_velocity']:.3f}) | "
            f"{t['mean_speed']:.2f} m/s | {t['timesteps']} steps, {t['train_wall_s']:.0f} s |"
        )
    evals = [str(Path(t["out"]) / "eval.json") for t in summary["trials"]]
    return "\n".join(lines) + "\n\n" + learning_tables(evals) + "\n"
