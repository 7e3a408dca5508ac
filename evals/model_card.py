"""The model card of a training run folder (DIR/README.md, copied into DIR/final/): the base
model, the recipe, the held-out results of base, warm start and final adapter, and a link to
the report. It replaces the card TRL writes, which names no base model."""

from __future__ import annotations

from pathlib import Path

from common.files import read_json_object
from evals.summaries import collect, fmt_ci, main_keys, markdown_table


def _cell(s: dict | None) -> str:
    return "" if not s or s.get("accuracy") is None else fmt_ci(s)


def write_model_card(out: Path, model_name: str, base_path: str, report: Path) -> Path:
    """Write DIR/README.md (and DIR/final/README.md when the adapter exists)."""
    out = Path(out)
    config = read_json_object(out / "config.json")
    runs = [(label, s) for label, s in collect([out]) if label in ("base", "warm-start", "final")]
    keys = main_keys(runs, config.get("eval", {}).get("actions"))
    lora = config.get("lora", {}).get("peft", {})
    tasks = ", ".join(t["domain"] for t in config["data"]["tasks"])
    shown = " and ".join(config["data"].get("modalities", ["text"]))
    w = config["warm_start"]
    warm = "none"
    on = "the base model"
    if w["enabled"]:
        warm = f"full-parameter SFT on oracle traces, at most {w['steps']} steps, in `warm-start/`"
        on = "`warm-start/`"
    hub_id = model_name if "/" in model_name and not Path(model_name).exists() else None
    lines = [
        "---",
        f"base_model: {hub_id}" if hub_id else "base_model: null",
        "library_name: peft",
        "tags: [trl, grpo, lora, entity-tracking]",
        "---",
        "",
        f"# {out.name}: a GRPO LoRA adapter for entity-state tracking",
        "",
        f"- Base model: `{model_name}` (loaded from `{base_path}`).",
        f"- Trained on: {tasks}, actions shown as {shown} (generated train split; no held-out "
        "input).",
        f"- Warm start: {warm}.",
        f"- Adapter: LoRA r={lora.get('r', 16)}, alpha={lora.get('lora_alpha', 32)}, "
        f"targets {lora.get('target_modules', 'all-linear')}; GRPO for {config['grpo']['steps']} "
        f"steps, saved in `final/` (load it on {on} with `peft.PeftModel`).",
        f"- Full evaluation, curves and controls: [{report.name}]({report.name}).",
        "",
        "Held-out accuracy with 95% intervals:",
        "",
        *markdown_table(
            ["task", *(label for label, _ in runs)],
            [[key, *(_cell(s.get(key)) for _, s in runs)] for key in keys],
        ),
    ]
    card = out / "README.md"
    card.write_text("\n".join(lines) + "\n")
    if (out / "final").is_dir():
        text = card.read_text().replace(f"({report.name})", f"(../{report.name})")
        (out / "final" / "README.md").write_text(text)
    return card
