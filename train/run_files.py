"""The files of a training run, checked before torch, zipfile or pickle see them.

A residual run folder (``train residual``) holds ``model.zip`` (an SB3 algorithm),
``vecnormalize.pkl`` (its observation statistics) and ``train.json``; a student run (``train
bc|dagger``) holds ``student.zip`` (an SB3 ``ActorCriticPolicy``) and ``train.json``.
``train.json`` is written last and records each file's SHA-256, so a folder whose files come
from two different runs is refused. Each check raises :class:`~so3loco.train.io.FileProblem`
naming the file and saying what is wrong; nothing here lets a torch, zipfile or pickle
traceback through.
"""

from __future__ import annotations

import pickle
import zipfile
from pathlib import Path

from .io import FileProblem, file_sha256, read_json

__all__ = [
    "MODEL",
    "NORMALIZATION",
    "META",
    "STUDENT",
    "zip_kind",
    "check_hashes",
    "read_meta",
    "load_normalization",
    "load_student_file",
    "load_sb3_model",
    "check_fits",
]

MODEL = "model.zip"
NORMALIZATION = "vecnormalize.pkl"
META = "train.json"
STUDENT = "student.zip"


def zip_kind(path: Path) -> str:
    """``"sb3_model"`` (``PPO.save``), ``"torch"`` (``policy.save``, a student) or an error.

    Raises :class:`FileProblem` when ``path`` is missing, truncated (no central directory,
    or a member whose CRC fails) or a zip of something else.
    """
    if not path.is_file():
        raise FileProblem(f"{str(path)!r} does not exist")
    if not zipfile.is_zipfile(path):
        raise FileProblem(f"{str(path)!r} is not a zip file (truncated or not a saved model)")
    try:
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
            bad = zf.testzip()
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as exc:
        raise FileProblem(f"{str(path)!r} is a damaged zip file: {exc}") from None
    if bad is not None:
        raise FileProblem(f"{str(path)!r} is damaged: its member {bad!r} fails its checksum")
    if "data" in names and "policy.pth" in names:
        return "sb3_model"
    if any(n.endswith("/data.pkl") for n in names):
        return "torch"
    raise FileProblem(f"{str(path)!r} is a zip file but not a saved so3loco or SB3 model")


def check_hashes(folder: Path, meta: dict) -> None:
    """Each file named in ``meta["files"]`` has the recorded SHA-256 (one run wrote them all);
    a ``files`` that is missing or not a table of names to hashes is a :class:`FileProblem`
    (the check would otherwise be skipped)."""
    files = meta.get("files")
    if (
        not isinstance(files, dict)
        or not files
        or not all(isinstance(k, str) and isinstance(v, str) for k, v in files.items())
    ):
        raise FileProblem(
            f"{str(folder / META)!r} has no table of its files' hashes ('files': "
            f"{files!r}): it is damaged or not a so3loco run's; retrain"
        )
    for name, digest in files.items():
        path = folder / name
        if not path.is_file():
            raise FileProblem(f"{str(path)!r} is missing (its {META} names it)")
        if file_sha256(path) != digest:
            raise FileProblem(
                f"{str(path)!r} is not the file its {META} recorded (another run's, or changed "
                f"since): retrain, or restore the run folder as it was written"
            )


def read_meta(folder: Path, keys: tuple[str, ...]) -> dict:
    """``folder/train.json`` with ``keys``, its files' hashes checked."""
    meta = read_json(folder / META, f"the run's {META}", keys)
    check_hashes(folder, meta)
    return meta


def check_fits(path: Path, policy, env) -> None:
    """``policy`` (an SB3 model or policy saved at ``path``) acts in ``env``'s spaces."""
    theirs = (policy.observation_space.shape, policy.action_space.shape)
    ours = (env.observation_space.shape, env.action_space.shape)
    if theirs != ours:
        raise FileProblem(
            f"{str(path)!r} acts on observations {theirs[0]} and actions {theirs[1]}; "
            f"{env.spec.id} ({env.spec.kwargs.get('action_mode')} mode) has {ours[0]} and "
            f"{ours[1]}"
        )


def load_normalization(path: Path, obs_shape: tuple[int, ...]):
    """A saved ``VecNormalize`` whose statistics fit observations of ``obs_shape``."""
    from stable_baselines3.common.vec_env import VecNormalize

    if not path.is_file():
        raise FileProblem(
            f"{str(path)!r} does not exist (a residual run saves it beside the model)"
        )
    try:
        with open(path, "rb") as fh:
            norm = pickle.load(fh)
    except (pickle.UnpicklingError, EOFError, AttributeError, ImportError, IndexError) as exc:
        raise FileProblem(f"{str(path)!r} is not a readable pickle (truncated?): {exc}") from None
    if not isinstance(norm, VecNormalize):
        raise FileProblem(f"{str(path)!r} holds a {type(norm).__name__}, not SB3's VecNormalize")
    if tuple(norm.obs_rms.mean.shape) != tuple(obs_shape):
        raise FileProblem(
            f"{str(path)!r} normalises observations of shape {norm.obs_rms.mean.shape}; the env's "
            f"are {tuple(obs_shape)}"
        )
    return norm


def load_student_file(path: Path):
    """A student ``ActorCriticPolicy`` from ``student.zip``, checked first."""
    from so3loco.policies.student import load_student

    kind = zip_kind(path)
    if kind == "sb3_model":
        raise FileProblem(
            f"{str(path)!r} is a stable-baselines3 algorithm (PPO/SAC), not a so3loco student: "
            f"give its run folder (with {META} and {NORMALIZATION}) instead"
        )
    try:
        policy = load_student(path)
    except Exception as exc:  # torch raises many kinds for a foreign pickle
        raise FileProblem(f"{str(path)!r} is not a so3loco student policy: {exc}") from None
    from stable_baselines3.common.policies import ActorCriticPolicy

    if not isinstance(policy, ActorCriticPolicy):
        raise FileProblem(f"{str(path)!r} holds a {type(policy).__name__}, not a student policy")
    return policy


def load_sb3_model(path: Path, algo_cls):
    """An SB3 algorithm of class ``algo_cls`` from ``model.zip``, checked first."""
    if zip_kind(path) != "sb3_model":
        raise FileProblem(
            f"{str(path)!r} is a student policy, not an SB3 {algo_cls.__name__} model"
        )
    try:
        return algo_cls.load(str(path), device="cpu")
    except Exception as exc:  # a model of another algorithm or SB3 version
        raise FileProblem(
            f"{str(path)!r} does not load as an SB3 {algo_cls.__name__} model: {exc}"
        ) from None
