"""Domain randomization: how the simulated robot may differ from the NMPC's nominal model.

Every field is off by default. Ranges are ``(min, max)`` sampled uniformly per episode.

| field            | applies to   | effect                                                    |
|------------------|--------------|-----------------------------------------------------------|
| mass_scale       | both         | trunk mass and inertia × s (a payload the NMPC ignores)   |
| friction         | articulated  | ground friction coefficient (the NMPC keeps its μ)        |
| motor_strength   | articulated  | joint torque limits × s                                   |
| leg_mass_scale   | articulated  | leg link masses and inertias × s                          |
| obs_noise        | both         | Gaussian noise of this standard deviation on observations |
| latency_steps    | both         | physics steps (1 ms) before a new period's forces apply   |
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Randomization"]

_ARTICULATED_ONLY = ("friction", "motor_strength", "leg_mass_scale")


def _range(name: str, value, positive: bool = True) -> tuple[float, float] | None:
    if value is None:
        return None
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a (min, max) pair, got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi and (lo > 0 or not positive)):
        raise ValueError(f"{name} must be finite with 0 < min <= max, got {value!r}")
    return lo, hi


@dataclass(frozen=True)
class Randomization:
    """Per-episode model mismatch (module docstring); all None / 0 means none."""

    mass_scale: tuple[float, float] | None = None
    friction: tuple[float, float] | None = None
    motor_strength: tuple[float, float] | None = None
    leg_mass_scale: tuple[float, float] | None = None
    obs_noise: float = 0.0
    latency_steps: int = 0

    def __post_init__(self) -> None:
        for name in ("mass_scale", "friction", "motor_strength", "leg_mass_scale"):
            object.__setattr__(self, name, _range(name, getattr(self, name)))
        if not (math.isfinite(self.obs_noise) and self.obs_noise >= 0):
            raise ValueError(f"obs_noise must be finite and >= 0, got {self.obs_noise!r}")
        if int(self.latency_steps) != self.latency_steps or not 0 <= self.latency_steps <= 25:
            raise ValueError(
                f"latency_steps must be an integer in [0, 25], got {self.latency_steps!r}"
            )

    def check_fidelity(self, fidelity: str) -> None:
        """``ValueError`` when a field needs legs the fidelity does not simulate."""
        if fidelity == "articulated":
            return
        used = [name for name in _ARTICULATED_ONLY if getattr(self, name) is not None]
        if used:
            raise ValueError(
                f"{used} randomize the legs, which the {fidelity!r} fidelity does not simulate; "
                f"use an articulated id (e.g. so3loco/Quadruped-v0)"
            )
