"""so3loco: Gymnasium locomotion environments with the NMPC on SO(3) inside.

The repository's root is the ``so3loco`` package; its folders are the subpackages
``so3loco.controller`` (numerics only), ``so3loco.envs``, ``so3loco.policies`` and
``so3loco.train``. Importing ``so3loco`` registers every environment id with Gymnasium:

    import gymnasium as gym
    import so3loco

    env = gym.make("so3loco/QuadrupedSRB-v0")
"""

from importlib.metadata import version as _version

from so3loco import envs  # noqa: F401  (registers the ids)

__version__ = _version("so3loco")
"""The installed distribution's version (``pyproject.toml``), as ``so3loco --version`` prints."""

__all__ = ["__version__", "envs"]
