"""The wheel carries its data: built, installed non-editable into a fresh venv, run elsewhere.

Also: every package folder is listed in pyproject.toml, and the data is read through
importlib.resources (no path computed from ``__file__``).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from pathlib import Path

import pytest

from teleop_live.core import resources

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ("pyproject.toml", "README.md", "teleop_live", "urdf", "web_config")


def _run(argv: list[str], cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    out = subprocess.run(
        argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False
    )
    assert out.returncode == 0, f"{argv}\n{out.stdout[-2000:]}\n{out.stderr[-4000:]}"
    return out


def test_every_package_folder_is_listed_in_pyproject():
    listed = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for p in (ROOT / "teleop_live").rglob("__init__.py")
    }
    assert found | {"teleop_live.urdf", "teleop_live.web_config"} == set(listed["packages"])
    assert listed["package-dir"] == {
        "teleop_live.urdf": "urdf",
        "teleop_live.web_config": "web_config",
    }


def test_no_module_computes_a_data_path_from_its_own_file():
    offenders = [
        str(p.relative_to(ROOT))
        for p in (ROOT / "teleop_live").rglob("*.py")
        if "__file__" in p.read_text(encoding="utf-8")
    ]
    assert offenders == []


def test_resources_resolve_inside_the_package():
    assert (resources.urdf_dir() / "planar_2dof.urdf").is_file()
    assert (resources.presets_dir() / "paper_sim.toml").is_file()
    assert (resources.zenoh_dir() / "embedded.json5").is_file()
    assert resources.dashboard_config_path().is_file()


@pytest.mark.slow
def test_wheel_installs_into_a_fresh_venv_and_runs_from_another_directory(tmp_path):
    """Build the wheel, install it non-editable into a fresh venv, run it from elsewhere.

    The wheel is built from a copy of the shipped files with this venv's setuptools
    (``--no-build-isolation --no-index``: no network). The fresh venv gets teleop-live alone
    (``--no-deps``): its dependencies (pinocchio, viser, zenoh, matplotlib: some 850 MB) are
    the ones already installed here, reached through a ``.pth`` file that adds this venv's
    site-packages *after* the fresh venv's own. Downloading and unpacking them again would
    take minutes and need an index; what this test is about is the package and its data,
    and ``teleop_live`` (with ``teleop_live.urdf`` and ``teleop_live.web_config``) is found
    in the fresh venv first, which the test checks. The commands run from an empty directory
    with no PYTHONPATH, so nothing from the repository tree can stand in for the wheel.
    """
    src = tmp_path / "src"
    src.mkdir()
    for name in SHIPPED:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(path, src / name)
    dist = tmp_path / "dist"
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
          "--no-index", "-w", str(dist), str(src)], cwd=tmp_path)  # fmt: skip
    (wheel,) = dist.glob("teleop_live-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for data in (
        "teleop_live/urdf/planar_2dof.urdf",
        "teleop_live/urdf/phantom_3dof.urdf",
        "teleop_live/web_config/scenarios/paper_sim.toml",
        "teleop_live/web_config/zenoh/embedded.json5",
        "teleop_live/web_config/dashboard.toml",
    ):
        assert data in names, data

    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], cwd=tmp_path)
    python = venv / "bin" / "python"
    purelib = _run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        cwd=tmp_path,
    ).stdout.strip()
    here = sysconfig.get_paths()["purelib"]
    Path(purelib, "teleop_live_test_deps.pth").write_text(
        f"import site; site.addsitedir({here!r})\n", encoding="utf-8"
    )
    _run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps",
          "--no-index", str(wheel)], cwd=tmp_path)  # fmt: skip

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    where = _run(
        [str(python), "-c", "import teleop_live, teleop_live.core.resources as r; "
         "print(teleop_live.__file__); print(r.presets_dir()); print(r.urdf_dir())"],
        cwd=elsewhere,
    ).stdout.split()  # fmt: skip
    assert all(Path(p).is_relative_to(venv) for p in where), where

    cli = str(venv / "bin" / "teleop-live")
    # the first run of a fresh install: its cache is cold, so it steps interpreted while
    # another process compiles the step, and waits for that process at exit
    # (P+d: its step compiles in 17 s against (16)'s 23 s, and the path is the same)
    out = _run([cli, "run", "paper_sim", "--controller", "p_d", "--duration", "1", "--json"],
               cwd=elsewhere)  # fmt: skip
    metrics = json.loads(out.stdout)
    assert metrics["samples"] == 1000 and metrics["scenario"] == "paper_sim"
    assert "compiling the step of" in out.stderr, out.stderr
    # the second starts compiled, from the cache the first one filled (inside the venv)
    out = _run([cli, "run", "paper_exp_600ms", "--controller", "p_d", "--duration", "0.5",
                "--json", "--figures", "figs"], cwd=elsewhere)  # fmt: skip
    assert "compiling" not in out.stderr, out.stderr
    assert json.loads(out.stdout)["samples"] == 500 and any((elsewhere / "figs").iterdir())
