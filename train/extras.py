"""The optional extras of pyproject.toml, and the check a command makes before it needs one."""

from __future__ import annotations

__all__ = ["EXTRAS", "MissingExtra", "require_extra"]

EXTRAS = {
    "train": ("torch", "stable_baselines3", "tensorboard"),
    "data": ("minari",),
    "video": ("imageio_ffmpeg",),
    "ray": ("ray",),
    "deploy": ("onnx", "onnxruntime"),
}
"""The optional extras of pyproject.toml and the modules each brings."""


class MissingExtra(RuntimeError):
    """A command needs an optional extra that is not installed."""


def require_extra(extra: str, what: str) -> None:
    """Raise :class:`MissingExtra` naming ``extra`` when one of its modules is missing."""
    import importlib.util

    missing = [m for m in EXTRAS[extra] if importlib.util.find_spec(m) is None]
    if missing:
        hint = (
            " (for a CPU-only torch, install torch's CPU build first: PyTorch publishes CPU "
            "wheels, its install page gives the command)"
            if "torch" in missing
            else ""
        )
        raise MissingExtra(
            f"{what} needs the {extra!r} extra, which is not installed ({', '.join(missing)} "
            f"missing): pip install 'so3loco[{extra}]'{hint}"
        )
