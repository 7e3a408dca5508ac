"""Minecraft as a MET-Bench domain: 4-way next-state rows (official schema) from simulated
episodes, the official prompt, and the commands for logs and questions over logs.
Row i depends only on (split, seed, i): one step drawn from episode i."""

from __future__ import annotations

import argparse
import json
import random
import sys
from collections.abc import Iterator
from typing import Any

from tqdm import tqdm

from common.config import add_arguments, check_range, from_namespace, seed_option
from common.errors import ConfigError, DataError
from common.files import atomic_path
from data_gen.crafting import episodes, mclog, minerl, vpt
from data_gen.crafting.episodes import EpisodeConfig
from data_gen.crafting.logs import load_log, log_paths
from data_gen.domain import Domain
from data_gen.domains.minecraft import questions, trace
from data_gen.prompts import compact_prompt, image_part
from data_gen.records import fingerprint, record_int, write_records
from rewards.scorers import choice_scorer

NAME = "minecraft"
CANDIDATES = 4  # MET-Bench's next-state questions are 4-way
MinecraftConfig = EpisodeConfig  # a record is one step of a simulated episode


# MET-Bench Minecraft prompt text (Cohen & Mooney, MIT licence).
_MC_TEXT = (
    "You are evaluating a Minecraft gameplay trajectory. You will see a JSON game-state snapshot "
    "and an action that was performed. Your task is to identify which of the candidate game "
    "states is the correct next state after the action was taken."
)
_MC_IMAGE = (
    "You are evaluating a Minecraft gameplay trajectory. You will see a first-person screenshot "
    "from the game and an action that was performed. Your task is to identify which of the "
    "candidate images shows the correct next frame after the action was taken."
)


def _mc_question(action: str, n: int, style: str, image: bool) -> str:
    what = (
        f"Which image (1-{n}) shows the correct next frame"
        if image
        else (f"Which game state (1-{n}) is the correct next state")
    )
    if style == "chain-of-thought":
        thing = "scene" if image else "game state"
        return (
            f'{what} after the action "{action}"? Think step by step about how the {thing} '
            f"should change given the action, then output your answer as FINAL ANSWER: [1-{n}]."
        )
    return (
        f'{what} after the action "{action}"? Output only a single number 1-{n}. '
        "Start the next message with FINAL ANSWER:"
    )


# --- commands: simulated logs, and questions over logs in any format ------------------------


def _logs(args: argparse.Namespace) -> str:
    check_range("--n", args.n, 1, 10_000_000)
    config = from_namespace(MinecraftConfig, args)
    # Written under a temporary name and renamed when complete: a killed run leaves nothing
    # that reads as a finished folder.
    with atomic_path(args.out, directory=True) as out:
        for j in tqdm(range(args.n), desc="episodes", unit="ep", disable=None):
            ep = episodes.sim_episode(NAME, args.split, args.seed, j, config.goal, config.noise)
            name = ep.header["episode_id"]
            if args.format == "mclog":
                mclog.write_log(ep, out / f"{name}.jsonl")
            elif args.format == "vpt":
                vpt.export_vpt(ep, out / f"{name}.jsonl")
            else:
                minerl.export_minerl(ep, out / f"v4_{name}")
    return f"wrote {args.n} {args.format} episodes to {args.out}"


def _episodes(args: argparse.Namespace) -> Iterator[mclog.Episode]:
    paths = log_paths(args.logs, args.source)
    args.skipped = 0
    for path in tqdm(paths, desc="logs", unit="ep", disable=None):
        try:
            yield load_log(path, args.source)
        except DataError as exc:
            if not args.skip_bad:
                raise
            args.skipped += 1
            print(f"skipped: {exc}", file=sys.stderr)


def _questions(args: argparse.Namespace) -> str:
    rng = random.Random(args.seed)
    rows = (q for ep in _episodes(args) for q in questions.log_questions(ep, rng))
    count = write_records(rows, args.out, inputs=[args.logs])
    return f"wrote {count} questions to {args.out} ({args.skipped} bad episodes skipped)"


class MinecraftDomain(Domain):
    name = NAME
    config_cls = MinecraftConfig
    scorer = choice_scorer(
        lambda row: CANDIDATES,
        trace=trace.check_trace,
        trace_fields=("initial_state", "candidate_states", "target"),
    )
    has_actions = False
    row_fields = ("candidate_states",)  # the trace checker's
    paper_style = "chain-of-thought"
    hub = ("vanyacohen/MET-Bench-Minecraft", "26a94db00630b8ba25f2b23e0db21feffe1f602a")
    hub_image_columns = (("image_initial_state", "image"), ("image_candidate_states", "images"))
    tokenizer_records = 100

    def generate(
        self, config: MinecraftConfig, split: str, seed: int, n: int, start: int = 0
    ) -> Iterator[dict]:
        config.validate()
        for idx in range(start, start + n):
            rng = random.Random(f"{NAME}/{split}/{seed}/{idx}")
            episode = episodes.sim_episode(NAME, split, seed, idx, config.goal, config.noise)
            row = rng.choice(list(questions.metbench_rows(episode, rng)))
            yield {"example_id": f"{NAME}-{split}-{idx:06d}", **row}

    def messages(self, example: dict, modality: str, style: str) -> list[dict]:
        """MET-Bench Minecraft next-state prompt: input state, action, numbered candidates."""
        action, candidates = example["action"], example["candidate_states"]
        if modality == "text":
            text = (
                f"{_MC_TEXT}\n\nAction performed: {action}\n\nInput state:\n"
                f"{example['initial_state']}\n\nCandidate next states:"
            )
            for i, state in enumerate(candidates, start=1):
                text += f"\n\nChoice {i}:\n{state}"
            text += "\n\n" + _mc_question(action, len(candidates), style, image=False)
            return [{"role": "user", "content": text}]
        if modality != "image":
            raise ConfigError(f"unknown modality {modality!r} (choose from text, image)")
        images = example.get("image_candidate_states")
        if not images or example.get("image_initial_state") is None:
            raise ConfigError(f"{example.get('example_id')}: image modality needs screenshots")
        parts = [
            {"type": "text", "text": f"{_MC_IMAGE}\n\nAction performed: {action}\n\nInput frame:"},
            image_part(example["image_initial_state"]),
            {"type": "text", "text": "\nCandidate next frames:"},
        ]
        for i, png in enumerate(images, start=1):
            parts += [{"type": "text", "text": f"\nChoice {i}:"}, image_part(png)]
        parts.append(
            {"type": "text", "text": "\n" + _mc_question(action, len(images), style, image=True)}
        )
        return [{"role": "user", "content": parts}]

    def training_prompt(self, example: dict) -> str:
        """The start state and the action, then each candidate as its change against the
        start followed by its number (`trace.candidate_lines`)."""
        head = f"{example['initial_state']}\naction {example['action']}"
        return compact_prompt(NAME, head, trace.candidate_lines(example))

    def write_trace(self, task: dict) -> str:
        return trace.write_trace(task)

    record_fields = ("initial_state", "action", "candidate_states", "correct_choice")

    def check_record(self, record: dict) -> None:
        """The official row's shape: JSON-object states, a text action, 4 distinct candidates
        and a 1-based answer. The real rows' state contents are not published, so the
        candidates are not replayed."""
        super().check_record(record)

        def state(value: object, name: str) -> dict:
            try:
                parsed = json.loads(value) if isinstance(value, str) else None
            except ValueError:
                parsed = None
            if not isinstance(parsed, dict):
                raise DataError(f"{name}: must be a JSON object as text")
            return parsed

        state(record["initial_state"], "initial_state")
        if not isinstance(record["action"], str) or not record["action"].strip():
            raise DataError("action: must be a non-empty text")
        candidates = record["candidate_states"]
        if not isinstance(candidates, list) or len(candidates) != CANDIDATES:
            raise DataError(f"candidate_states: must be a list of {CANDIDATES} states")
        parsed = [state(c, f"candidate_states[{k}]") for k, c in enumerate(candidates)]
        if any(parsed.index(p) != k for k, p in enumerate(parsed)):
            raise DataError("candidate_states: two candidates are the same state")
        record_int(record["correct_choice"], "correct_choice", 1, CANDIDATES)

    def fingerprint(self, record: dict, n: int | None = None) -> str:
        """Official fingerprint of a Minecraft row: the parsed state, action and candidates."""
        try:
            return fingerprint(
                [
                    json.loads(record["initial_state"]),
                    record["action"],
                    [json.loads(c) for c in record["candidate_states"]],
                ]
            )
        except (TypeError, ValueError) as exc:
            raise DataError(f"{record.get('example_id')}: not a Minecraft row ({exc})") from None

    def cut(self, record: dict, n: int | None = None, where: str = "record") -> dict:
        return dict(record, domain=NAME, target=record["correct_choice"])

    def tokenizer_texts(self) -> list[str]:
        rows = self.generate(MinecraftConfig(), "train", 0, self.tokenizer_records)
        texts = []
        for i, row in enumerate(rows):
            task = self.cut(row)
            texts += [self.training_prompt(task), self.write_trace(task)]
            if i < 20:
                texts.append(self.messages(task, "text", self.paper_style)[0]["content"])
        return texts

    def add_commands(self, sub: Any) -> None:
        p = sub.add_parser("minecraft-logs", help="simulated episodes as logs")
        p.add_argument("--n", type=int, required=True, help="number of episodes")
        p.add_argument("--seed", type=seed_option, default=0)
        add_arguments(p, MinecraftConfig)
        p.add_argument("--split", choices=("train", "test"), default="train")
        p.add_argument("--out", required=True, help="output folder")
        p.add_argument("--format", choices=("mclog", "minerl", "vpt"), default="mclog")
        p.set_defaults(handler=_logs)

        p = sub.add_parser("minecraft-questions", help="questions over logs in any format")
        p.add_argument(
            "--logs", required=True, help="a folder of mclog/VPT jsonl or MineRL streams"
        )
        p.add_argument("--source", choices=("mclog", "minerl", "vpt"), default="mclog")
        p.add_argument("--seed", type=seed_option, default=0)
        p.add_argument("--skip-bad", action="store_true", help="skip and count corrupt episodes")
        p.add_argument("--out", required=True)
        p.set_defaults(handler=_questions)


DOMAIN = MinecraftDomain()
