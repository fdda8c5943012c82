"""The compiled kernels' cache is named by the package's sources: an edit in any module (a
kernel another one inlines included) compiles afresh instead of loading the old code."""

import numba

import so3loco
from so3loco import kernel_cache_dir


def _tree(tmp_path, termination="LOW = 0.4\n"):
    for package in ("controller", "envs", "policies", "train"):
        (tmp_path / package).mkdir(exist_ok=True)
        (tmp_path / package / "__init__.py").write_text("")
    (tmp_path / "envs" / "termination.py").write_text(termination)
    return tmp_path


def test_an_edit_in_any_module_names_another_cache_folder_and_removes_the_old(tmp_path):
    root = _tree(tmp_path)
    first = kernel_cache_dir(root, environ={})
    assert first.parent == root / "__pycache__" and first.name.startswith("numba-")
    assert kernel_cache_dir(root, environ={}) == first  # the same sources, the same folder
    first.mkdir(parents=True)
    (root / "envs" / "termination.py").write_text("LOW = 0.3\n")  # an inlined callee's module
    second = kernel_cache_dir(root, environ={})
    assert second != first and not first.exists()
    # the tests, the commands and the policies hold no kernels: they do not count
    (root / "tests").mkdir()
    (root / "tests" / "test_x.py").write_text("x = 1\n")
    (root / "train" / "cli.py").write_text("x = 2\n")
    assert kernel_cache_dir(root, environ={}) == second


def test_numba_caches_under_numba_cache_dir_when_set_and_the_package_uses_its_folder(tmp_path):
    root = _tree(tmp_path)
    theirs = kernel_cache_dir(root, environ={"NUMBA_CACHE_DIR": str(tmp_path / "elsewhere")})
    assert theirs.parent == tmp_path / "elsewhere" and theirs.name.startswith("so3loco-numba-")
    assert numba.config.CACHE_DIR == str(kernel_cache_dir()) and so3loco.envs is not None
