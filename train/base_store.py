"""The skills base, built once: a run whose embedded model is pretrained on generic skills
(`train.skills_base`) takes the pretrained weights from a store entry made from the same
inputs, else pretrains them and adds an entry to the user's store.

An entry is named by the hash of what the weights depend on: the embedded model's settings
(its seed included), the tokenizer the run built (so the entry fits the run's tokens) and
the skills training's constants and first rows. Two stores are searched: the entries the
project ships (`train/bases/`: the quickstart's seeds 0-2, rebuilt by `make bases`), then
the user's (`$STATETRACK_BASE_STORE`, else `$XDG_CACHE_HOME/statetrack/bases`). The base's
training seconds come with its weights (`skills.json`), so the compute ledger counts them
wherever it was built.

    python -m train.base_store --config configs/quickstart.yaml --seeds 0 1 2 --out DIR
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from common.cli import OneLineParser
from common.config import seed_option
from common.errors import ConfigError, DataError
from common.files import atomic_path, read_json_object, write_json
from data_gen.skills import KINDS, skill_rows
from evals.models import user_cache
from train.config import TrainConfig, load_config
from train.default_model import TinyModelConfig, build_default_model
from train.skills_base import BATCH, FIRST_LINES, LEARNING_RATE, REPORT, value_words

SHIPPED = Path(__file__).with_name("bases")
WEIGHTS = "model.safetensors"
TOKENIZER = "tokenizer.json"
KEY = "key.json"  # what an entry was built from and its files' sizes; written last
BUILT_WITH = "built_with"  # in KEY, not in the name: the library versions of the build
STORE_ENV = "STATETRACK_BASE_STORE"


def store_root() -> Path:
    """The user's store: `$STATETRACK_BASE_STORE`, else beside the model cache."""
    if os.environ.get(STORE_ENV):
        return Path(os.environ[STORE_ENV]).expanduser()
    return user_cache() / "bases"


def built_with() -> dict[str, str]:
    """The installed versions of the libraries that write the tokenizer and the weights."""
    import importlib.metadata

    return {name: importlib.metadata.version(name) for name in ("tokenizers", "torch")}


def base_domains(cfg: TrainConfig) -> list[str]:
    """The domains whose formats the run's tokenizer is trained on: the training tasks'
    and the evals', in order, each once."""
    names = [t.domain for t in cfg.data.tasks] + list(cfg.eval.domains)
    return list(dict.fromkeys(names))


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def base_key(folder: Path, config: TinyModelConfig) -> dict:
    """What the pretrained weights of the model built in `folder` depend on."""
    from transformers import AutoTokenizer

    words = value_words(AutoTokenizer.from_pretrained(folder))
    rows = skill_rows(config.seed, words, KINDS, (1, config.skills_lines))
    first = json.dumps([next(rows) for _ in range(BATCH)], sort_keys=True).encode()
    return {
        "model": dataclasses.asdict(config),
        "tokenizer_sha256": _sha256((folder / TOKENIZER).read_bytes()),
        "skills": {"batch": BATCH, "learning_rate": LEARNING_RATE, "first_lines": FIRST_LINES},
        "first_rows_sha256": _sha256(first),
    }


def entry_name(key: dict) -> str:
    return _sha256(json.dumps(key, sort_keys=True).encode())[:16]


def whole(entry: Path) -> bool:
    """The entry holds every file at the size recorded when it was added."""
    try:
        sizes = read_json_object(entry / KEY)["files"]
        return all((entry / name).stat().st_size == size for name, size in sizes.items())
    except (DataError, OSError, KeyError, TypeError, AttributeError):
        return False


def find(name: str, roots: Sequence[Path] | None = None) -> Path | None:
    """The first whole entry of that name in `roots` (default: the shipped store, then the
    user's)."""
    for root in (SHIPPED, store_root()) if roots is None else roots:
        if whole(root / name):
            return root / name
    return None


def add(root: Path, key: dict, folder: Path) -> Path:
    """Store the pretrained weights and report of the model in `folder` under `root`."""
    target = root / entry_name(key)
    with atomic_path(target, directory=True) as tmp:
        for name in (WEIGHTS, REPORT):
            shutil.copyfile(folder / name, tmp / name)
        files = {name: (tmp / name).stat().st_size for name in (WEIGHTS, REPORT)}
        write_json(tmp / KEY, {**key, "files": files, BUILT_WITH: built_with()})
    return target


def build_base(
    config: TinyModelConfig,
    domains: Sequence[str],
    folder: Path,
    roots: Sequence[Path] | None = None,
    store: Path | None = None,
) -> Path | None:
    """Build the embedded model into `folder`. With `config.skills_steps`, its pretrained
    weights come from the first whole entry in `roots` (default: the shipped store, then the
    user's), else are trained here and added to `store` (default: the user's); returns the
    entry used or added (None when the model has no skills base, or storing failed)."""
    build_default_model(folder, config, domains)
    if not config.skills_steps:
        return None
    key = base_key(folder, config)
    entry = find(entry_name(key), roots)
    if entry is not None:
        shutil.copyfile(entry / WEIGHTS, folder / WEIGHTS)
        report = read_json_object(entry / REPORT)
        write_json(folder / REPORT, {**report, "entry": entry.name})
        print(f"skills base: from the store ({entry})", file=sys.stderr, flush=True)
        return entry
    from train.skills_base import pretrain_skills

    pretrain_skills(folder, config.skills_steps, config.skills_lines, config.seed)
    try:
        return add(store or store_root(), key, folder)
    except (DataError, OSError) as exc:
        print(f"skills base: not stored ({exc})", file=sys.stderr, flush=True)
        return None


def main(argv: Sequence[str] | None = None) -> int:
    parser = OneLineParser(prog="python -m train.base_store", description=__doc__)
    parser.add_argument("--config", required=True, help="a YAML file under configs/")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--seeds", nargs="+", type=seed_option, default=[0])
    parser.add_argument("--out", default=None, help="the store to add to (default: the user's)")
    args = parser.parse_args(argv)
    try:
        cfg = load_config(args.config, args.set)
        if not cfg.model.embedded.skills_steps:
            raise ConfigError(f"{args.config}: model.embedded.skills_steps is 0; no base to build")
        store = Path(args.out) if args.out else store_root()
        for seed in args.seeds:
            config = dataclasses.replace(cfg.model.embedded, seed=seed)
            with tempfile.TemporaryDirectory() as tmp:
                entry = build_base(config, base_domains(cfg), Path(tmp), roots=(), store=store)
            if entry is None:
                raise DataError(f"store {store} is not writable")
            print(entry, flush=True)
    except (ConfigError, DataError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
