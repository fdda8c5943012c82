"""so3loco.policies: the NMPC expert, students and the residual composition.

* :class:`NMPCExpert` — the env's NMPC behind stable-baselines3's ``predict`` interface.
* :func:`make_student`, :func:`fit_bc` — an SB3 ``ActorCriticPolicy`` trained by behaviour
  cloning on (observation, expert action) pairs; :func:`ppo_from_student` hands one to
  PPO to fine-tune.
* :mod:`so3loco.policies.residual` — what a residual policy observes and how its action
  composes with the NMPC's forces.

torch and stable-baselines3 come from the ``train`` extra: ``pip install so3loco[train]``.
"""

from .expert import NMPCExpert

__all__ = ["NMPCExpert", "make_student", "fit_bc", "load_student", "student_bytes"]


def __getattr__(name):  # the student needs torch: import it only when asked for
    if name in ("make_student", "fit_bc", "load_student", "student_bytes"):
        from . import student

        return getattr(student, name)
    raise AttributeError(name)
