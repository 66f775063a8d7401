"""Shared fixtures: paths of the repo's URDFs and scenario presets."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def planar_urdf() -> Path:
    return ROOT / "urdf" / "planar_2dof.urdf"


@pytest.fixture
def phantom_urdf() -> Path:
    return ROOT / "urdf" / "phantom_3dof.urdf"
