"""The folders are the layers of docs/architecture.md, and the imports keep to them.

`lint-imports` reads the contracts from pyproject.toml ([tool.importlinter]): a layers contract
(imports point down the list of folders, never up; `|` siblings import neither of each other)
and a forbidden one (the dashboard never reaches the engine, the recorders or the dynamics).
"""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import teleop_live

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = Path(teleop_live.__file__).parent


def test_lint_imports_keeps_every_contract():
    lint = Path(sys.executable).with_name("lint-imports")
    done = subprocess.run(
        [str(lint), "--no-cache"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "0 broken" in done.stdout, done.stdout
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    contracts = config["tool"]["importlinter"]["contracts"]
    assert {c["type"] for c in contracts} >= {"layers", "forbidden"}
    for contract in contracts:
        assert f"{contract['name']} KEPT" in done.stdout, done.stdout


def test_every_folder_of_the_package_is_a_layer():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    (layers,) = [c for c in config["tool"]["importlinter"]["contracts"] if c["type"] == "layers"]
    named = {m.strip() for layer in layers["layers"] for m in layer.split("|")}
    folders = {
        f"teleop_live.{p.name}"
        for p in PACKAGE.iterdir()
        if p.is_dir() and (p / "__init__.py").exists() and p.name not in ("urdf", "web_config")
    }
    assert folders == named


def test_at_most_two_modules_at_the_package_root():
    modules = sorted(
        p.name for p in PACKAGE.glob("*.py") if p.name not in ("__init__.py", "__main__.py")
    )
    assert len(modules) <= 2, modules


def test_the_old_params_name_is_the_module_itself():
    from teleop_live import params
    from teleop_live.core import params as core_params

    assert params is core_params
    assert params.param is core_params.param
