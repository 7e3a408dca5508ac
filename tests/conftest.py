from __future__ import annotations

import contextlib
import io
import os
import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

# The suite runs offline: no model or dataset is looked up on the hub (one test sends a request
# to it on purpose). Under pytest-xdist each worker, and what it starts, gets its share of the
# cores instead of torch's default of all of them.
os.environ.setdefault("HF_HUB_OFFLINE", "1")
_WORKERS = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
if _WORKERS > 1:
    os.environ.setdefault("OMP_NUM_THREADS", str(max(1, (os.cpu_count() or 1) // _WORKERS)))

ROOT = Path(__file__).resolve().parent.parent
# The real CaT-Bench questions, for the tests that need them: the file this variable names
# (CI sets it), beside the recipe graphs and the authors' answers of the same release.
CATBENCH_ENV = "STATETRACK_CATBENCH"


@pytest.fixture(scope="session", autouse=True)
def _own_base_store(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Skills bases the tests build go to a store of their own, not the user's."""
    from train.base_store import STORE_ENV

    with pytest.MonkeyPatch.context() as patch:
        patch.setenv(STORE_ENV, str(tmp_path_factory.mktemp("bases")))
        yield


def run_main(main: Callable[[list[str]], int], *argv: str) -> subprocess.CompletedProcess:
    """A command's `main(argv)` in this process, with what `python -m` would give back: the exit
    code and the text written to stdout and stderr (no interpreter start, no imports again)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(argv))
        except SystemExit as stop:
            code = stop.code if isinstance(stop.code, int) else 1
    return subprocess.CompletedProcess(list(argv), code, out.getvalue(), err.getvalue())


def catbench_file() -> Path | None:
    named = os.environ.get(CATBENCH_ENV)
    return Path(named).resolve() if named and Path(named).is_file() else None


@pytest.fixture(scope="session")
def catbench_dir() -> Path:
    """The folder of the CaT-Bench question file: `catbench_test_real_2840.jsonl`, `erfgc/`
    and `reference_answers/`."""
    path = catbench_file()
    if path is None:
        pytest.skip(f"CaT-Bench data not found: set {CATBENCH_ENV} to its question file")
    return path.parent


# the sizes of every tiny embedded model the tests build
TINY = {"hidden_size": 32, "layers": 1, "heads": 2, "intermediate_size": 64, "vocab_size": 512}


def build_tiny_model(path: Path, domains: list[str], **options) -> Path:
    """A small randomly initialised checkpoint built locally (tokenizer included), with
    `options` for TinyModelConfig's other fields."""
    from train.default_model import TinyModelConfig, build_default_model

    return build_default_model(path, TinyModelConfig(**TINY, **options), domains)


@pytest.fixture(scope="session")
def tiny_model(tmp_path_factory) -> Path:
    return build_tiny_model(tmp_path_factory.mktemp("tiny-model"), ["shell", "chess"])


def build_tiny_vlm(path: Path, **vision) -> Path:
    """A small randomly initialised LLaVA checkpoint with its processor."""
    return build_tiny_model(
        path, ["shell"], vision=True, vision_hidden_size=16, vision_layers=1, **vision
    )


@pytest.fixture(scope="session")
def tiny_vlm(tmp_path_factory) -> Path:
    return build_tiny_vlm(tmp_path_factory.mktemp("tiny-vlm"))


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Modules with end-to-end runs (marked smoke or real_model) first: under pytest-xdist the
    longest modules start at once and the short ones fill in behind them."""
    long = {
        i.path for i in items if i.get_closest_marker("smoke") or i.get_closest_marker("real_model")
    }
    items.sort(key=lambda item: item.path not in long)
