"""The package list, found: the root is the package ``so3loco`` and every folder under its
four folders that holds an ``__init__.py`` is one of its subpackages, so a new subpackage
cannot be left out of the wheel (the metadata is ``pyproject.toml``'s). This file itself, a
module of the root's folder, is left out."""

from setuptools import find_packages, setup
from setuptools.command.build_py import build_py

FOLDERS = ("controller", "envs", "policies", "train")


class BuildPackage(build_py):
    """``build_py`` without this file among the root package's modules."""

    def find_package_modules(self, package, package_dir):
        modules = super().find_package_modules(package, package_dir)
        return [m for m in modules if not (package == "so3loco" and m[1] == "setup")]


setup(
    packages=["so3loco"]
    + [f"so3loco.{p}" for p in find_packages(".", include=[f"{f}*" for f in FOLDERS])],
    cmdclass={"build_py": BuildPackage},
)
