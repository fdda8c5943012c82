"""Robots as data: one frozen dataclass describes a morphology for the NMPC and for MuJoCo.

The number of legs is ``len(robot.hips)``; no code branches on it.

Feasibility (``docs/paper.md``): over one gait cycle the stance legs must carry the
weight, ``Σ_i T_stance,i · f_max ≥ m g T_cycle`` with margin. The quadruped is Table I. The
others are chosen so that every gait listed for them in
:mod:`so3loco.controller.planner.gaits` has a support margin
``Σ_i T_stance,i f_max / (m g T_cycle)`` of at least 2, the margin of Table I's
own trot (2.1) (``Gait.support_margin``; a test checks it):

* monopod: one leg, 12 kg, hopping 0.1 s down, 0.15 s up → margin 2.3 (43 kg would give 0.6).
  A light body on a single leg
  is what a pogo hopper is; the inertia is that of a 0.3 × 0.2 × 0.4 m box of that mass.
* biped: 25 kg on two legs 0.2 m apart; a tall-ish trunk (pitch/roll inertia 0.6 / 0.5) that
  slows the tipping the point feet cannot resist directly.
* tripod: 20 kg, hips on a circle of radius 0.2 m at 120° spacing.
* quintaped: 45 kg, hips on a regular pentagon of radius 0.3 m; Table I's leg and limits.

Force limits ``f_min`` / ``f_max`` bound the normal force, ``mu`` the linearised friction
cone (14); Table I gives 10 N, 666 N and 0.6.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

__all__ = [
    "Robot",
    "ROBOTS",
    "get_robot",
    "MONOPOD",
    "BIPED",
    "TRIPOD",
    "QUADRUPED",
    "QUINTAPED",
    "QUADRUPED_LONG_LEGS",
    "QUADRUPED_FLIP",
]


@dataclass(frozen=True)
class Robot:
    """A legged robot seen as a single rigid body with massless point feet.

    Attributes:
        name: identifier used by ``get_robot`` and the environments.
        mass: total mass m (kg).
        inertia: body-frame inertia diagonal (Ixx, Iyy, Izz) at the nominal posture (kg m²).
        hips: hip positions in the body frame, one (x, y, z) per leg (m); the COM is the origin.
        leg_names: one short name per leg, same order as ``hips``.
        leg_length: the leg's maximum length, hip to foot (m).
        nominal_height: COM height above the contact surface when standing (m).
        body_size: trunk box extents (length, width, height) (m), for rendering and collisions.
        f_min, f_max: bounds on the normal force of a stance foot (N), (14).
        mu: friction coefficient of the linearised cone (14).
    """

    name: str
    mass: float
    inertia: tuple[float, float, float]
    hips: tuple[tuple[float, float, float], ...]
    leg_names: tuple[str, ...]
    leg_length: float
    nominal_height: float
    body_size: tuple[float, float, float]
    f_min: float = 10.0
    f_max: float = 666.0
    mu: float = 0.6
    _hip_array: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ValueError(
                f"a robot's name must be an identifier (letters, digits, _), got {self.name!r}"
            )
        if len(self.hips) != len(self.leg_names) or not self.hips:
            raise ValueError(
                f"robot {self.name!r}: {len(self.hips)} hips but {len(self.leg_names)} leg names"
            )
        numbers = {
            "mass": self.mass,
            "leg_length": self.leg_length,
            "nominal_height": self.nominal_height,
            "f_min": self.f_min,
            "f_max": self.f_max,
            "mu": self.mu,
            "inertia": self.inertia,
            "hips": self.hips,
            "body_size": self.body_size,
        }
        for field_name, value in numbers.items():
            if not np.all(np.isfinite(np.asarray(value, dtype=float))):
                raise ValueError(f"robot {self.name!r}: {field_name} must be finite, got {value!r}")
        if self.mass <= 0 or min(self.inertia) <= 0:
            raise ValueError(f"robot {self.name!r}: mass and inertia must be positive")
        if not self.mu > 0:
            raise ValueError(f"robot {self.name!r}: mu must be > 0, got {self.mu!r}")
        if not 0 <= self.f_min < self.f_max:
            raise ValueError(f"robot {self.name!r}: need 0 <= f_min < f_max")
        weight = 9.81 * self.mass
        if len(self.hips) * self.f_max < weight:
            raise ValueError(
                f"robot {self.name!r}: {len(self.hips)} feet at f_max {self.f_max} N cannot hold "
                f"its weight {weight:.1f} N"
            )
        if not 0 < self.nominal_height < self.leg_length:
            raise ValueError(
                f"robot {self.name!r}: nominal_height must be in (0, leg_length), got "
                f"{self.nominal_height!r} with leg_length {self.leg_length!r}"
            )
        hips = np.array(self.hips, dtype=float)
        reach = float(np.max(np.linalg.norm(hips[:, :2], axis=1)))
        if reach > 3.0 * self.leg_length:
            raise ValueError(
                f"robot {self.name!r}: a hip {reach:.2f} m from the COM on {self.leg_length} m "
                f"legs (more than 3 leg lengths): the legs cannot reach under the body"
            )
        object.__setattr__(self, "_hip_array", hips)

    @property
    def n_legs(self) -> int:
        return len(self.hips)

    @property
    def hip_array(self) -> np.ndarray:
        """Hip positions in the body frame, ``(n_legs, 3)``."""
        return self._hip_array

    @property
    def inertia_matrix(self) -> np.ndarray:
        """Body-frame inertia tensor I, ``(3, 3)``."""
        return np.diag(self.inertia)


def _ring(radius: float, n: int, phase: float = 0.0) -> tuple[tuple[float, float, float], ...]:
    return tuple(
        (
            round(radius * math.cos(phase + 2 * math.pi * i / n), 12),
            round(radius * math.sin(phase + 2 * math.pi * i / n), 12),
            0.0,
        )
        for i in range(n)
    )


def _box_inertia(m: float, lx: float, ly: float, lz: float) -> tuple[float, float, float]:
    return (m * (ly**2 + lz**2) / 12, m * (lx**2 + lz**2) / 12, m * (lx**2 + ly**2) / 12)


MONOPOD = Robot(
    name="monopod",
    mass=12.0,
    inertia=_box_inertia(12.0, 0.3, 0.2, 0.4),
    hips=((0.0, 0.0, 0.0),),
    leg_names=("leg",),
    leg_length=0.34,
    nominal_height=0.3,
    body_size=(0.3, 0.2, 0.4),
)

BIPED = Robot(
    name="biped",
    mass=25.0,
    inertia=(0.6, 0.5, 0.15),
    hips=((0.0, 0.1, 0.0), (0.0, -0.1, 0.0)),
    leg_names=("L", "R"),
    leg_length=0.34,
    nominal_height=0.3,
    body_size=(0.2, 0.3, 0.45),
)

TRIPOD = Robot(
    name="tripod",
    mass=20.0,
    inertia=(0.3, 0.3, 0.4),
    hips=_ring(0.2, 3),
    leg_names=("L0", "L1", "L2"),
    leg_length=0.34,
    nominal_height=0.3,
    body_size=(0.4, 0.4, 0.1),
)

QUADRUPED = Robot(
    name="quadruped",
    mass=43.0,
    inertia=(0.41, 2.1, 2.1),
    hips=((0.3, 0.128, 0.0), (0.3, -0.128, 0.0), (-0.3, 0.128, 0.0), (-0.3, -0.128, 0.0)),
    leg_names=("FL", "FR", "RL", "RR"),
    leg_length=0.34,
    nominal_height=0.3,
    body_size=(0.6, 0.256, 0.1),
)

QUINTAPED = Robot(
    name="quintaped",
    mass=45.0,
    inertia=(1.0, 1.0, 1.8),
    hips=_ring(0.3, 5),
    leg_names=("L0", "L1", "L2", "L3", "L4"),
    leg_length=0.34,
    nominal_height=0.3,
    body_size=(0.6, 0.6, 0.1),
)

# Table I's body on longer legs, for the back-flip (:func:`so3loco.controller.backflip`): with
# the 0.34 m leg the flip's touch-down needs a hip-to-foot distance of ~0.43 m for one control
# period (the body still pitched as the feet land; measured while designing the flip), which
# a real leg of Table I cannot give.
QUADRUPED_LONG_LEGS = Robot(
    name="quadruped_long_legs",
    mass=QUADRUPED.mass,
    inertia=QUADRUPED.inertia,
    hips=QUADRUPED.hips,
    leg_names=QUADRUPED.leg_names,
    leg_length=0.45,
    nominal_height=0.3,
    body_size=QUADRUPED.body_size,
)

# Table I's body on legs of 0.65 m, for the articulated back-flip (``so3loco/
# QuadrupedBackflip-v0``): legs with knees run out of reach where massless ones do not. On
# 0.45 m legs the front feet push 319 N of the 587 N planned in the last period of the push
# (they straighten before the take-off); on 0.45 or 0.55 m legs the flip falls in 3 of 3
# trials (trials by hand, with the flip's leg design, LEG_DESIGNS in
# envs/fidelity/articulated_fidelity.py).
QUADRUPED_FLIP = replace(QUADRUPED_LONG_LEGS, name="quadruped_flip", leg_length=0.65)

ROBOTS: dict[str, Robot] = {
    r.name: r
    for r in (MONOPOD, BIPED, TRIPOD, QUADRUPED, QUINTAPED, QUADRUPED_LONG_LEGS, QUADRUPED_FLIP)
}


def get_robot(name: str) -> Robot:
    """The robot called ``name``; ``ValueError`` naming the valid ones otherwise."""
    try:
        return ROBOTS[name]
    except KeyError:
        raise ValueError(f"unknown robot {name!r}; valid robots: {sorted(ROBOTS)}") from None
