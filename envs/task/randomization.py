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

from dataclasses import dataclass

from ..arguments import check_int, check_number, check_range

__all__ = ["Randomization", "RANDOMIZED"]

RANDOMIZED = {
    "srb": dict(mass_scale=(0.8, 1.2), obs_noise=0.01, latency_steps=1),
    "articulated": dict(
        mass_scale=(0.8, 1.2),
        friction=(0.5, 1.0),
        motor_strength=(0.85, 1.15),
        obs_noise=0.01,
        latency_steps=1,
    ),
}
"""The randomization ``--randomize`` trains and evaluates under, by fidelity: a payload of
±20 %, friction 0.5 to 1.0 and motor strength 0.85 to 1.15 (articulated), observation noise
of 0.01 and a physics step of latency (a fixed one: latency is not drawn per episode)."""

MAX_SCALE = 10.0
"""The largest scale (mass, legs' mass, motor strength) or friction coefficient taken: ten
times the nominal is past any robot's mismatch (1e300 made every episode end "nonfinite")."""

_ARTICULATED_ONLY = ("friction", "motor_strength", "leg_mass_scale")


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
            value = getattr(self, name)
            if value is not None:  # scales and friction are positive: 0 < min <= max
                value = check_range(
                    name, value, minimum=0.0, exclusive_minimum=True, maximum=MAX_SCALE
                )
            object.__setattr__(self, name, value)
        object.__setattr__(self, "obs_noise", check_number("obs_noise", self.obs_noise, 0.0))
        object.__setattr__(
            self, "latency_steps", check_int("latency_steps", self.latency_steps, 0, 25)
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
