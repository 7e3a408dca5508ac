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


@pytest.fixture(scope="session")
def tiny_model(tmp_path_factory) -> Path:
    """A small randomly initialised checkpoint built locally (tokenizer included)."""
    from train.default_model import TinyModelConfig, build_default_model

    path = tmp_path_factory.mktemp("tiny-model")
    config = TinyModelConfig(
        hidden_size=32, layers=1, heads=2, intermediate_size=64, vocab_size=512
    )
    return build_default_model(path, config, ["shell", "chess"])


TINY_VLM = {"hidden_size": 32, "layers": 1, "heads": 2, "intermediate_size": 64, "vocab_size": 512}


def build_tiny_vlm(path: Path, **vision) -> Path:
    """A small randomly initialised LLaVA checkpoint with its processor."""
    from train.default_model import TinyModelConfig, build_default_model

    config = TinyModelConfig(
        **TINY_VLM, vision=True, vision_hidden_size=16, vision_layers=1, **vision
    )
    return build_default_model(path, config, ["shell"])


@pytest.fixture(scope="session")
def tiny_vlm(tmp_path_factory) -> Path:
    return build_tiny_vlm(tmp_path_factory.mktemp("tiny-vlm"))
