from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared"


@pytest.fixture(scope="session")
def catbench_dir() -> Path:
    path = SHARED / "catbench"
    if not (path / "catbench_test_real_2840.jsonl").exists():
        pytest.skip(f"CaT-Bench data not found at {path} (expected ../shared/catbench)")
    return path
