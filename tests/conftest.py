"""Shared test set-up: LSL on loopback, offscreen MuJoCo, and the real-data folder."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
os.environ.setdefault("LSLAPICFG", str(REPO / "lsl_api.cfg"))
os.environ.setdefault("MUJOCO_GL", "egl")

#: ``../shared/data`` beside the checkout: real recordings by other labs (never copied here).
SHARED_DATA = REPO.parent / "shared" / "data"


@pytest.fixture
def shared_data() -> Path:
    """Path to ``../shared/data``; skips the test when the folder is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real recordings not available at {SHARED_DATA}")
    return SHARED_DATA
