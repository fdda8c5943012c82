"""``so3loco export RUN --out DIR``: a trained run as ``policy.onnx`` and ``policy.json``.

RUN is a student (``student.zip`` or its ``train bc|dagger`` folder) or a ``train residual``
folder (PPO or SAC, with its ``VecNormalize`` statistics folded into the graph). The run's
``train.json`` gives the task; every file is checked first (:mod:`.run_files`). The folder
is written whole or not at all (a staging folder, renamed). What the files hold:
:mod:`so3loco.policies.deployed`; how the graph is made: :mod:`so3loco.policies.export`.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from .io import FileProblem, atomic_folder
from .rollout import make_env, resolve_env_id
from .run_files import (
    META,
    MODEL,
    NORMALIZATION,
    STUDENT,
    check_fits,
    load_normalization,
    load_sb3_model,
    load_student_file,
    read_meta,
)
from .rundir import InUse

__all__ = ["export_run"]


def _run_folder(run: Path) -> tuple[Path, str]:
    """The run's folder and its kind, ``"student"`` or ``"residual"``."""
    if run.is_file() and run.name in (STUDENT, MODEL):
        run = run.parent
    if run.is_dir() and (run / MODEL).is_file():
        return run, "residual"
    if run.is_dir() and (run / STUDENT).is_file():
        return run, "student"
    raise FileProblem(
        f"{str(run)!r} is not a trained run: give a train bc|dagger folder (or its "
        f"{STUDENT}) or a train residual folder (with {MODEL})"
    )


def export_run(run, out, overwrite: bool = False) -> Path:
    """Export ``run`` to the folder ``out`` (refused when it exists, unless ``overwrite``);
    returns ``out``."""
    from so3loco.policies.deployed import FORMAT, ONNX_FILE, SPEC_FILE
    from so3loco.policies.export import actor_graph, actor_layers

    folder, kind = _run_folder(Path(run))
    out = Path(out)
    if out.exists() and not overwrite:
        raise InUse(f"{str(out)!r} exists; pass --overwrite to replace it, or pick another --out")
    if not (folder / META).is_file():
        raise FileProblem(f"{str(folder)!r} has no {META}: the task of the run is not known")
    meta = read_meta(folder, ("config",))
    config = meta["config"]
    env_id = resolve_env_id(config["env_id"])
    env_kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in config["env_kwargs"]}
    mode = config.get("action_mode", "grf") if kind == "residual" else "grf"
    env = make_env(
        env_id,
        mode,
        config.get("gait"),
        config.get("speed"),
        config.get("push"),
        config.get("seconds", 10.0),
        env_kwargs,
    )
    try:
        normalization = None
        if kind == "residual":
            from stable_baselines3 import PPO, SAC

            algo = config.get("algo")
            if algo not in ("ppo", "sac"):
                raise FileProblem(f"{str(folder / META)!r} names the algorithm {algo!r}")
            model = load_sb3_model(folder / MODEL, {"ppo": PPO, "sac": SAC}[algo])
            check_fits(folder / MODEL, model, env)
            norm = load_normalization(folder / NORMALIZATION, env.observation_space.shape)
            normalization = {
                "mean": norm.obs_rms.mean.tolist(),
                "var": norm.obs_rms.var.tolist(),
                "epsilon": float(norm.epsilon),
                "clip": float(norm.clip_obs),
            }
            actor = model.policy if algo == "ppo" else model.actor
        else:
            algo = "dagger" if config.get("rounds", 1) > 1 else "bc"
            actor = load_student_file(folder / STUDENT)
            check_fits(folder / STUDENT, actor, env)
        layers, squashed = actor_layers(actor)
        box = env.action_space
        graph = actor_graph(layers, squashed, box.low, box.high, normalization)
        spec = _spec(env, config, kind, algo, mode, normalization)
    finally:
        env.close()
    data = graph.SerializeToString()
    spec = {"format": FORMAT, **spec, "onnx_sha256": hashlib.sha256(data).hexdigest()}
    with atomic_folder(out, replace=overwrite) as tmp:
        (tmp / ONNX_FILE).write_bytes(data)
        (tmp / SPEC_FILE).write_text(json.dumps(spec, indent=2) + "\n")
    return out


def _spec(env, config: dict, kind: str, algo: str, mode: str, normalization) -> dict:
    """``policy.json`` without its format and hash (:mod:`so3loco.policies.deployed`)."""
    u = env.unwrapped
    layout = {name: [s.start, s.stop] for name, s in u.obs_layout.items()}
    box = env.action_space
    return {
        "kind": kind,
        "algo": algo,
        "env_id": env.spec.id,
        "robot": u.robot.name,
        "gait": u.gait.name,
        "task": {k: config.get(k) for k in ("speed", "push", "seconds")},
        "env_kwargs": config["env_kwargs"],
        "imports": config.get("imports", []),
        "observation": {"size": int(env.observation_space.shape[0]), "layout": layout},
        "normalization": normalization,
        "action": {
            "size": int(box.shape[0]),
            "low": box.low.tolist(),
            "high": box.high.tolist(),
            "mode": mode,
            "f_max": float(u.robot.f_max),
            "residual_scale": float(u.config.residual_scale),
        },
    }
