import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")


def _import_mutated_copies(root: Path) -> None:
    """Under ``make mutation`` (mutmut runs these tests from its copy, ``mutants/``): every
    ``so3loco.controller.*`` and ``so3loco.envs.*`` import gives the mutated copy, imported
    by the module name mutmut gave its mutants (``controller.*``, ``envs.*``)."""
    import importlib.abc
    import importlib.util
    import types
    from importlib.metadata import version

    mutated = ("controller", "envs")

    class MutatedCopies(importlib.abc.MetaPathFinder, importlib.abc.Loader):
        def find_spec(self, fullname, path, target=None):
            if fullname.split(".")[:2] in (["so3loco", m] for m in mutated):
                return importlib.util.spec_from_loader(fullname, self)
            return None

        def create_module(self, spec):
            return importlib.import_module(spec.name.removeprefix("so3loco."))

        def exec_module(self, module):
            pass

    sys.path.insert(0, str(root))
    # the package's own __init__ (the repository's root, above mutants/), run in a module
    # with no path of its own: its `from so3loco import envs` gives the mutated copy, which
    # registers the ids; its other subpackages come from the install
    init = root.parent / "__init__.py"
    package = types.ModuleType("so3loco")
    package.__path__ = []
    package.__file__ = str(init)
    sys.modules["so3loco"] = package
    sys.meta_path.insert(0, MutatedCopies())
    exec(compile(init.read_text(), str(init), "exec"), package.__dict__)
    assert package.__version__ == version("so3loco")


UNDER_MUTMUT = Path(__file__).resolve().parent.parent.name == "mutants"
if UNDER_MUTMUT:
    _import_mutated_copies(Path(__file__).resolve().parent.parent)

    import pytest

    @pytest.fixture(autouse=True)
    def _cold_caches():
        """mutmut forks each test run from a process that ran the suite: the module caches of
        QP sparsity patterns would already hold what a mutant of the
        code that fills them should make. Each test starts with them empty, as in a fresh
        process."""
        from so3loco.controller.mpc import qp

        qp._PATTERNS.clear()
        yield
