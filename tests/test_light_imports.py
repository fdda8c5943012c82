"""The controller is a library: it imports where neither Gymnasium nor MuJoCo is installed,
and the ids register with Gymnasium alone (MuJoCo is read when an env is made)."""

import subprocess
import sys

import pytest

_BLOCK = "import sys\nfor _m in {blocked!r}: sys.modules[_m] = None  # an import of it fails\n"


def _run(blocked: tuple[str, ...], body: str) -> subprocess.CompletedProcess:
    code = _BLOCK.format(blocked=blocked) + body
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)


def test_the_controller_imports_and_plans_without_gymnasium_or_mujoco():
    r = _run(
        ("gymnasium", "mujoco"),
        "import so3loco.controller as c\n"
        "import so3loco\n"
        "assert 'gymnasium' not in sys.modules or sys.modules['gymnasium'] is None\n"
        "print(so3loco.__version__, sorted(c.ROBOTS)[:2])\n",
    )
    assert r.returncode == 0, r.stderr
    assert "biped" in r.stdout


def test_without_mujoco_the_ids_register_and_an_env_names_what_is_missing():
    r = _run(
        ("mujoco",),
        "import gymnasium as gym\n"
        "import so3loco\n"
        "ids = [i for i in gym.registry if i.startswith('so3loco/')]\n"
        "print(len(ids), 'so3loco/Go1-v0' in ids)\n"
        "gym.make('so3loco/QuadrupedSRB-v0')\n",
    )
    assert r.stdout.split() == ["20", "True"]
    assert r.returncode != 0 and "mujoco" in r.stderr


def test_the_version_of_a_checkout_never_installed_is_its_pyprojects(monkeypatch):
    from importlib.metadata import PackageNotFoundError
    from pathlib import Path

    import so3loco

    def not_installed(name):
        raise PackageNotFoundError(name)

    monkeypatch.setattr(so3loco, "_version", not_installed)
    pyproject = Path(so3loco.__file__).resolve().parent / "pyproject.toml"
    if not pyproject.exists():
        pytest.skip("an installed wheel has no pyproject.toml beside it")
    assert f'version = "{so3loco._own_version()}"' in pyproject.read_text().splitlines()
