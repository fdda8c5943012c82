"""The residual composition, in one place.

A residual policy acts in an env made with ``action_mode="residual"``. Every step the env
solves its controller (the NMPC by default) at the current state and applies

    f_i = Π_i( u_MPC,i + residual_scale · f_max · S a_i )

* ``a_i ∈ [-1, 1]³`` is leg i's part of the action, in the contact surface frame
  ``S = [t₁ t₂ n]`` (tangential, tangential, normal);
* ``residual_scale`` (default 0.2, an env kwarg) times the robot's ``f_max`` is the largest
  correction, 133 N per axis for Table I's quadruped;
* ``Π_i`` projects onto the contact schedule and the force limits: swing legs get 0 (15);
  stance legs get ``f_n`` clipped to [f_n,min, f_max], then each tangential component to
  ``μ (f_n + f_pull)`` (14) — the same projection the ``"grf"`` mode uses.

The residual observes the env's observation (the table in ``LeggedEnv``'s docstring),
which includes the command, the orientation and position errors, the feet and the gait
phase; ``info["mpc"]`` carries the statistics of the controller solve that acted. A zero
action is the controller alone (the env's ``controller``, the compiled NMPC by default).
"""

from so3loco.controller import ForceLimits

__all__ = ["ForceLimits"]
