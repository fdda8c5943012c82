"""so3loco: Gymnasium locomotion environments with the NMPC on SO(3) inside.

The repository's root is the ``so3loco`` package; its folders are the subpackages
``so3loco.controller`` (numerics only), ``so3loco.envs``, ``so3loco.policies`` and
``so3loco.train``. Importing ``so3loco`` registers every environment id with Gymnasium:

    import gymnasium as gym
    import so3loco

    env = gym.make("so3loco/QuadrupedSRB-v0")
"""

import hashlib as _hashlib
import os as _os
from importlib.metadata import version as _version
from pathlib import Path as _Path

import numba as _numba

_PACKAGES = ("controller", "envs")
"""The folders whose modules hold compiled kernels."""


def kernel_cache_dir(root: _Path | None = None, environ=_os.environ) -> _Path:
    """The folder numba caches the compiled kernels in: named by a hash of the sources of
    the folders that hold kernels (``controller/``, ``envs/``).

    numba keys a cached kernel on its own file only, and a kernel inlines kernels of other
    modules (``inline="always"``): an edit there would leave the cache serving the old code
    (a changed fall rule in ``envs/termination.py`` went unseen by ``envs/step_summary.py``'s
    cached ``summarize``). Any change to the sources names another folder, so it compiles
    afresh (~30 s once). The folder is ``__pycache__/numba-<hash>`` beside the package where
    that is writable (older ``numba-*`` folders there are removed), else
    ``~/.cache/so3loco/numba-<hash>``, or under ``NUMBA_CACHE_DIR`` where that is set.
    """
    root = _Path(__file__).resolve().parent if root is None else _Path(root)
    digest = _hashlib.sha1()
    for package in _PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            digest.update(path.relative_to(root).as_posix().encode())
            digest.update(path.read_bytes())
    name = f"numba-{digest.hexdigest()[:16]}"
    if environ.get("NUMBA_CACHE_DIR"):
        return _Path(environ["NUMBA_CACHE_DIR"]) / f"so3loco-{name}"
    local = root / "__pycache__"
    if _os.access(root, _os.W_OK) and (not local.exists() or _os.access(local, _os.W_OK)):
        for old in local.glob("numba-*") if local.exists() else ():
            if old.name != name:
                _remove_tree(old)
        return local / name
    return _Path.home() / ".cache" / "so3loco" / name


def _remove_tree(path: _Path) -> None:
    import shutil

    shutil.rmtree(path, ignore_errors=True)  # another process may be using it: best effort


# before any kernel is decorated (numba reads CACHE_DIR as each one is)
_numba.config.CACHE_DIR = str(kernel_cache_dir())

try:
    import gymnasium as _gymnasium  # noqa: F401
except ImportError:  # the controller alone: numerics, no ids to register
    pass
else:
    from so3loco import envs  # noqa: E402, F401  (registers the ids; MuJoCo on first use)


def _own_version() -> str:
    """The installed distribution's version, or ``pyproject.toml``'s for a checkout on the
    path that was never installed."""
    from importlib.metadata import PackageNotFoundError

    try:
        return _version("so3loco")
    except PackageNotFoundError:
        import re

        pyproject = (_Path(__file__).resolve().parent / "pyproject.toml").read_text()
        return re.search(r'(?m)^version = "([^"]+)"', pyproject).group(1)


__version__ = _own_version()
"""The installed distribution's version (``pyproject.toml``), as ``so3loco --version`` prints."""

__all__ = ["__version__", "envs", "kernel_cache_dir"]
