"""Fixtures of the assembly tests."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture
def layout(tmp_path: Path) -> tuple[Path, Path]:
    """``(inputs dir, output dir)`` under tmp_path."""
    inputs, out = tmp_path / "inputs", tmp_path / "out"
    inputs.mkdir()
    return inputs, out
