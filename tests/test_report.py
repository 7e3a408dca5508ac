from __future__ import annotations

import json

import pytest
from PIL import Image

from common.files import OUTPUT_MARKER
from evals.report import collect, write_report


def _summary(acc: float, lo: float, hi: float) -> dict:
    return {"count": 10, "accuracy": acc, "accuracy_ci_lower": lo, "accuracy_ci_upper": hi}


def _cat(f1: float) -> dict:
    prf = {"precision": f1, "recall": f1, "f1": f1}
    return {
        "dep": prf,
        "nondep": prf,
        "macro_f1": f1,
        "tc": 50.0,
        "unparsed": 0.0,
        "yes_rate": 0.5,
        "n": 2840,
    }


def test_training_run_folder_reports_checkpoints_in_order(tmp_path):
    run = tmp_path / "run"
    for name, acc in [
        ("checkpoint-20", 0.9),
        ("base", 0.3),
        ("checkpoint-5", 0.6),
        ("warm-start", 0.5),
        ("final", 0.95),
    ]:
        d = run / "evals" / name
        d.mkdir(parents=True)
        summaries = {  # intervals that hold their accuracies, as the runners write them
            f"shell/text@{n}": _summary(acc / n * 2, min(0.1, acc / n * 2), 0.99) for n in (2, 4, 8)
        }
        summaries["catbench/A"] = _cat(acc / 2)
        (d / "summary.json").write_text(json.dumps(summaries))
    (run / OUTPUT_MARKER).touch()  # a run folder this tool wrote
    assert [label for label, _ in collect([run])] == [
        "base",
        "warm-start",
        "checkpoint-5",
        "checkpoint-20",
        "final",
    ]
    path = write_report([str(run)])
    text = path.read_text()
    assert "| checkpoint-20 |" in text and "0.450 [0.100, 0.990]" in text
    assert "CaT-Bench" in text and "| base | A |" in text
    for png in ("metbench_accuracy.png", "accuracy_vs_actions.png", "catbench.png"):
        assert f"({png})" in text
        with Image.open(run / png) as img:
            assert img.size[0] > 300


def test_several_benchmark_runs_side_by_side(tmp_path):
    for name in ("a", "b"):
        d = tmp_path / name
        d.mkdir()
        (d / "summary.json").write_text(json.dumps({"chess/text@10": _summary(0.5, 0.4, 0.6)}))
    path = write_report([str(tmp_path / "a"), str(tmp_path / "b")], str(tmp_path / "out"))
    text = path.read_text()
    assert "| a |" in text and "| b |" in text and "Chess extras" in text
    assert not (tmp_path / "out" / "accuracy_vs_actions.png").exists()  # one action count


def test_curves_include_the_control(tmp_path):
    from evals.training_report import curve, verdict_lines

    run = tmp_path / "run"
    points = {
        "evals/warm-start": 0.5,
        "evals/checkpoint-10": 0.7,
        "evals/checkpoint-20": 0.9,
        "sft-control/evals/checkpoint-10": 0.55,
        "sft-control/evals/checkpoint-20": 0.6,
    }
    for name, acc in points.items():
        (run / name).mkdir(parents=True)
        entry = _summary(acc, acc - 0.05, acc + 0.05)
        (run / name / "summary.json").write_text(json.dumps({"shell/text": entry}))
    (run / OUTPUT_MARKER).touch()
    assert [s for s, _ in curve(run)] == [0, 10, 20]
    assert [s for s, _ in curve(run / "sft-control")] == [10, 20]
    (row,) = [line for line in verdict_lines(run, ["shell/text"]) if line.startswith("| shell")]
    # no response rows: the accuracies are shown, the paired comparisons are n/a
    assert row.split(" | ")[3:6] == ["n/a", "0.600 [0.550, 0.650]", "n/a"]
    report = write_report([str(run)]).read_text()
    assert "![Accuracy against the training step](curves.png)" in report
    assert (run / "curves.png").exists()


def test_the_transfer_matrix_has_a_row_per_run_and_stage(tmp_path):
    from evals.transfer import matrix

    cells = {
        ("text",): {"text": 0.9, "image": 0.3},
        ("image",): {"text": 0.0, "image": 0.8},
        ("text", "image"): {"text": 0.85, "image": 0.75},
    }
    dirs = []
    for modalities, accuracy in cells.items():
        run = tmp_path / "-".join(modalities)
        config = {"data": {"modalities": list(modalities)}, "eval": {"actions": [10]}}
        (run / "evals").mkdir(parents=True)
        (run / "config.json").write_text(json.dumps(config))
        for stage, drop in (("warm-start", 0.1), ("final", 0.0)):
            summaries = {
                f"shell/{m}@{n}": dict(
                    _summary(max(a - drop, 0.0), 0.0, 1.0), baseline={"accuracy": 0.31}
                )
                for m, a in accuracy.items()
                for n in (5, 10)  # a sweep: only the main count (10) is a cell
            }
            summaries["shell/text@10"]["invalid_pred_count"] = 3
            summaries["chess/text@10"] = _summary(0.1, 0.0, 0.2)  # judged on text only
            (run / "evals" / stage).mkdir()
            (run / "evals" / stage / "summary.json").write_text(json.dumps(summaries))
        dirs.append(run)
    columns, rows = matrix(dirs)
    assert columns == ["shell/text", "shell/image"]
    assert [(label, stage) for label, stage, _ in rows] == [
        (label, stage)
        for label in ("text", "image", "text+image")
        for stage in ("warm-start", "final")
    ]
    assert rows[3][2]["shell/image"]["accuracy"] == 0.8  # image run, final
    assert abs(rows[2][2]["shell/image"]["accuracy"] - 0.7) < 1e-9  # its warm start
    report = write_report([str(d) for d in dirs], out=str(tmp_path / "out")).read_text()
    section = report[report.index("## Text/image transfer") :]
    assert (
        "| text+image | final | 0.850 [0.000, 1.000] (3 unparsed) | 0.750 [0.000, 1.000] |"
        in section
    )
    assert "No tracking (the start state): shell 0.310." in section
    assert Image.open(tmp_path / "out" / "transfer.png").size[0] > 100


FOREIGN = [
    ('{"accuracy": 0.5}', "'accuracy' is not a task key"),
    ('{"shell/text": 5}', "shell/text is not a task summary"),
    ('{"shell/text": {"accuracy": "high"}}', "shell/text.accuracy is not a number"),
    ('{"shell/text": {"accuracy": 0.5', "not valid JSON"),
    ("[1, 2]", "expected a JSON object, got list"),
]


@pytest.mark.parametrize("text,message", FOREIGN)
def test_foreign_or_truncated_summaries_are_one_line_errors(tmp_path, capsys, text, message):
    from evals.cli import main

    (tmp_path / "evals" / "base").mkdir(parents=True)
    (tmp_path / "evals" / "base" / "summary.json").write_text(text)
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert message in err and "summary.json" in err and len(err.strip().splitlines()) == 1, err


def test_a_truncated_run_config_is_a_one_line_error(tmp_path, capsys):
    from evals.cli import main

    (tmp_path / "evals" / "base").mkdir(parents=True)
    (tmp_path / "evals" / "base" / "summary.json").write_text(
        json.dumps({"shell/text@2": _summary(0.5, 0.4, 0.6)})
    )
    (tmp_path / "config.json").write_text('{"eval": {"actions": [')
    (tmp_path / OUTPUT_MARKER).touch()
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "config.json: not valid JSON" in err and len(err.strip().splitlines()) == 1, err


def test_report_markdown_prints_the_tables_without_the_plots(tmp_path):
    from conftest import run_main

    from evals.cli import main

    d = tmp_path / "a"
    d.mkdir()
    (d / "summary.json").write_text(json.dumps({"shell/text@10": _summary(0.5, 0.4, 0.6)}))
    (d / OUTPUT_MARKER).touch()
    proc = run_main(main, "report", str(d), "--markdown")
    assert proc.returncode == 0
    written = (d / "report.md").read_text()
    assert "![" in written and "![" not in proc.stdout
    kept = set(proc.stdout.splitlines())
    assert kept <= set(written.splitlines())
    assert "| a | 0.500 [0.400, 0.600] |" in proc.stdout
    # every table and line of text is kept; a heading goes only when only a plot was under it
    for line in written.splitlines():
        assert line in kept or line.startswith(("![", "#")) or not line.strip(), line


def test_markdown_without_plots_drops_the_headings_left_empty():
    from evals.cli import without_plots

    text = "# R\n\n## Curves\n\n![c](c.png)\n\n## Verdicts\n\n| a |\n\n![r](r.png)\n\n## Last\n"
    assert without_plots(text) == "# R\n\n## Verdicts\n\n| a |\n"
    fence = "## Samples\n\n```\n# not a heading\n# nor this\n```\n"
    assert without_plots(fence) == fence.rstrip("\n")
