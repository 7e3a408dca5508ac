"""MET-Bench answer parsing and scoring, rule for rule as the official scorer.

Chess: the prediction is taken from the bottom-most line that mentions "final answer" and holds
exactly one valid 6-field FEN (after `\\boxed` and the characters `` `*[](){}'",;:. `` become
spaces). Choice tasks (shell 1..3, Minecraft 1..4): the text after the last `FINAL ANSWER:`, up to
the line end, must fully match an optional `choice|candidate|shell` word and one digit.

Validation of FEN windows is done with C-level string operations that accept exactly what
`chess.Board(fen)` accepts (a property test checks the two agree), so a 1 MB adversarial
response is scored in linear time.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache

import chess

from rewards.stats import clustered_interval, wilson_half_width, wilson_interval

# --- Chess FEN extraction --------------------------------------------------------------------

_CLEAN_CHARS = "`*[](){}'\",;:."
# python-chess accepts c as a piece when c.lower() is a piece letter: that includes U+212A.
_PIECES = "pnbrqkPNBRQK\u212a"
_EXPAND = str.maketrans(
    {**{c: "x" for c in _PIECES}, **{str(d): "x" * d for d in range(1, 9)}, "~": "", "/": "/"}
)
_SHAPE = re.compile(r"x{8}(?:/x{8}){7}")
_ADJACENT_DIGITS = re.compile(r"[1-8][1-8]")
_BAD_TILDE = re.compile(r"(?:^|[^" + _PIECES + r"])~")
_SQUARES = frozenset(chess.SQUARE_NAMES)


@lru_cache(maxsize=65536)
def _board_part_ok(part: str) -> bool:
    """True iff python-chess's board-part parser accepts `part`."""
    return (
        _SHAPE.fullmatch(part.translate(_EXPAND)) is not None
        and _ADJACENT_DIGITS.search(part) is None
        and _BAD_TILDE.search(part) is None
    )


def _int_ok(text: str) -> bool:
    try:
        return int(text) >= 0
    except ValueError:
        return False


def fen_window_ok(tokens: list[str], i: int) -> bool:
    """True iff `chess.Board(" ".join(tokens[i:i + 6]))` would succeed."""
    return (
        tokens[i + 1] in ("w", "b")
        and tokens[i].count("/") == 7
        and chess.FEN_CASTLING_REGEX.match(tokens[i + 2]) is not None
        and (tokens[i + 3] == "-" or tokens[i + 3] in _SQUARES)
        and _int_ok(tokens[i + 4])
        and _int_ok(tokens[i + 5])
        and _board_part_ok(tokens[i])
    )


def _single_fen(line: str) -> str | None:
    """The one valid FEN window of a cleaned line, or None for none or several."""
    if line.count("/") < 7:
        return None
    tokens = line.split()
    found = None
    for i in range(len(tokens) - 5):
        if tokens[i + 1] in ("w", "b") and fen_window_ok(tokens, i):
            if found is not None:
                return None
            found = " ".join(tokens[i : i + 6])
    return found


def _clean(text: str) -> str:
    # A chain of str.replace: linear and fast on any text (str.translate is slow off ASCII).
    text = text.replace("\\boxed{", " ").replace("\\boxed", " ")
    for char in _CLEAN_CHARS:
        text = text.replace(char, " ")
    return text


def _candidate_lines(text: str) -> list[str]:
    """Cleaned lines that mention "final answer" and could hold a FEN, bottom-up."""
    lowered = text.lower().splitlines()
    keep = [i for i, low in enumerate(lowered) if "final answer" in low]
    if not keep:
        return []
    lines = text.splitlines()  # same line breaks as the lowered text
    keep = [i for i in keep if lines[i].count("/") >= 7]
    if not keep:
        return []
    if len(keep) > 8:
        cleaned = _clean(text).splitlines()
        return [cleaned[i] for i in reversed(keep)]
    return [_clean(lines[i]) for i in reversed(keep)]


def final_answer_fens(text: object) -> list[str]:
    """Every 'final answer' line's single FEN, bottom-up (the first is the official answer)."""
    return [fen for line in _candidate_lines(str(text)) if (fen := _single_fen(line)) is not None]


def parse_chess_fen(text: object) -> str | None:
    """The predicted FEN (as written, 6 fields) or None: the official bottom-up rule."""
    for line in _candidate_lines(str(text)):
        fen = _single_fen(line)
        if fen is not None:
            return fen
    return None


def squares(fen: str) -> str:
    """64 characters, a8..h1, '.' for empty: the placement of a FEN python-chess accepts."""
    placement = fen.split()[0].replace("~", "").replace("\u212a", "K")
    return "".join("." * int(c) if c.isdigit() else c for c in placement if c != "/")


# --- Choice extraction -----------------------------------------------------------------------

FINAL_ANSWER = re.compile(r"final\s+answer\s*:\s*", re.IGNORECASE)
LINE_BREAK = re.compile(r"\r\n|[\n\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029]")


@lru_cache(maxsize=16)
def _choice_pattern(maximum: int) -> re.Pattern[str]:
    return re.compile(
        r"(?:(?:choice|candidate|shell)\s*#?\s*)?([1-" + str(maximum) + r"])[.!]?", re.IGNORECASE
    )


def answer_line_end(text: str) -> int | None:
    """Where the first complete answer line ends (just after its newline), or None: a
    `FINAL ANSWER:` marker followed by a non-empty line. Generation stops there."""
    for match in FINAL_ANSWER.finditer(text):
        newline = text.find("\n", match.end())
        if newline >= 0 and text[match.end() : newline].strip():
            return newline + 1
    return None


def through_answer_line(text: str) -> str:
    """The text up to the end of its first complete answer line, or all of it."""
    end = answer_line_end(text)
    return text if end is None else text[:end]


def after_last_final_answer(text: str) -> str | None:
    last = None
    for last in FINAL_ANSWER.finditer(text):  # noqa: B007
        pass
    return None if last is None else text[last.end() :]


def parse_choice(response: object, maximum: int) -> int | None:
    """The chosen option 1..maximum, or None (the official strict rule)."""
    if not response:
        return None
    text = str(response).strip()
    tail = after_last_final_answer(text)
    if tail is not None:
        text = tail.strip()
        text = LINE_BREAK.split(text, maxsplit=1)[0] if text else ""
    text = text.replace("\\boxed", "")
    for char in "`*{}[]":
        text = text.replace(char, "")
    text = text.strip()
    match = _choice_pattern(maximum).fullmatch(text)
    return int(match.group(1)) if match else None


def final_answer_count(text: str) -> int:
    return sum(1 for _ in FINAL_ANSWER.finditer(text))


def final_answer_tails(text: str) -> set[str]:
    """The distinct texts between each FINAL ANSWER marker and the next marker or line end."""
    segments = FINAL_ANSWER.split(text)[1:]
    return {LINE_BREAK.split(segment, maxsplit=1)[0] for segment in segments}


# --- Per-example scores ----------------------------------------------------------------------


class TargetError(ValueError):
    """A ground-truth value the official scorer would refuse (it exits)."""


@dataclass(frozen=True)
class ChessTarget:
    squares: str
    fen: str  # python-chess normalised
    changed: tuple[int, ...]  # squares where the initial position and the target differ


def _parse_gt(fen: object) -> chess.Board:
    text = str(fen).strip().split("\n")[0].replace("`", "").replace("*", "")
    try:
        return chess.Board(fen=text)
    except ValueError:
        raise TargetError(f"invalid target FEN: {fen!r}") from None


@lru_cache(maxsize=4096)
def chess_target(target: str, initial: str | None) -> ChessTarget:
    gt = _parse_gt(target)
    gt_squares = squares(gt.fen())
    init_squares = (
        squares(_parse_gt(initial).fen()) if initial is not None else squares(chess.STARTING_FEN)
    )
    changed = tuple(i for i in range(64) if gt_squares[i] != init_squares[i])
    return ChessTarget(gt_squares, gt.fen(), changed)


def score_chess(target: str, response: object, initial: str | None = None) -> dict:
    """Official per-example chess metrics (successes of 64 squares, exact matches, legality,
    changed-square successes)."""
    gt = chess_target(str(target), None if initial is None else str(initial))
    result = {
        "invalid_pred": 1,
        "successes": 0,
        "trials": 64,
        "exact_match": 0,
        "exact_board_match": 0,
        "exact_match_trials": 1,
        "legal_board": 0,
        "changed_sq_successes": 0,
        "changed_sq_trials": len(gt.changed),
    }
    fen = parse_chess_fen(response) if response else None
    if fen is not None:
        board = chess.Board(fen)
        pred = squares(fen)
        same_board = pred == gt.squares
        result.update(
            invalid_pred=0,
            successes=sum(a == b for a, b in zip(pred, gt.squares, strict=True)),
            exact_board_match=int(same_board),
            exact_match=int(same_board and board.fen() == gt.fen),
            legal_board=int(board.status() == chess.STATUS_VALID),
            changed_sq_successes=sum(pred[i] == gt.squares[i] for i in gt.changed),
        )
    result["changed_successes"] = result["changed_sq_successes"]
    result["changed_trials"] = result["changed_sq_trials"]
    return result


@lru_cache(maxsize=16)
def _choice_values(maximum: int) -> dict[str, int]:
    return {str(i): i for i in range(1, maximum + 1)}


def choice_target(target: object, maximum: int) -> int:
    value = _choice_values(maximum).get(str(target))
    if value is None:
        raise TargetError(f"invalid target {target!r}: expected 1..{maximum}")
    return value


def score_choice(target: object, response: object, maximum: int) -> dict:
    """Official per-example score for shell (maximum 3) and Minecraft (maximum 4)."""
    gt = choice_target(target, maximum)
    pred = parse_choice(response, maximum) if response else None
    return {
        "invalid_pred": int(pred is None),
        "successes": int(pred is not None and pred == gt),
        "trials": 1,
    }


# --- Aggregation -----------------------------------------------------------------------------


def aggregate(results: list[dict], ci: str = "wilson") -> dict:
    """The official summary over per-example results (MET-Bench `aggregate_scores`); `ci` is
    "wilson" (choice tasks) or "clustered" (chess: the normal interval across examples)."""
    count = len(results)
    successes = sum(r["successes"] for r in results)
    trials = sum(r["trials"] for r in results)
    accuracy = successes / trials if trials > 0 else 0.0
    is_chess = ci == "clustered"
    if is_chess:
        lower, upper = clustered_interval((r["successes"], r["trials"]) for r in results)
    else:
        lower, upper = wilson_interval(successes, trials) if trials else (0.0, 0.0)
    summary = {
        "count": count,
        "invalid_pred_count": sum(r["invalid_pred"] for r in results),
        "accuracy": accuracy,
        "accuracy_pm": (upper - lower) / 2 if lower is not None else None,
        "accuracy_ci_lower": float(lower) if lower is not None else None,
        "accuracy_ci_upper": float(upper) if upper is not None else None,
        "accuracy_ci_method": "normal_across_examples" if is_chess else "wilson",
        "accuracy_ci_unit": "example",
    }
    exact_trials = sum(r.get("exact_match_trials", 0) for r in results)
    if exact_trials > 0:
        exact = sum(r.get("exact_match", 0) for r in results)
        board = sum(r.get("exact_board_match", 0) for r in results)
        summary.update(
            exact_match=exact / exact_trials,
            exact_match_pm=wilson_half_width(exact, exact_trials),
            exact_match_count=exact,
            exact_board_match=board / exact_trials,
            exact_board_match_pm=wilson_half_width(board, exact_trials),
            exact_board_match_count=board,
        )
    changed_trials = sum(r.get("changed_trials", 0) for r in results)
    if changed_trials > 0:
        changed = sum(r.get("changed_successes", 0) for r in results)
        low, high = clustered_interval(
            (r.get("changed_successes", 0), r.get("changed_trials", 0)) for r in results
        )
        summary.update(
            changed_square_accuracy=changed / changed_trials,
            changed_square_accuracy_pm=(high - low) / 2 if low is not None else None,
            changed_square_accuracy_ci_lower=low,
            changed_square_accuracy_ci_upper=high,
            changed_square_successes=changed,
            changed_square_trials=changed_trials,
        )
    if results and "partial" in results[0]:
        summary["partial_credit"] = sum(r["partial"] for r in results) / count
    if results and "legal_board" in results[0]:
        legal = sum(r.get("legal_board", 0) for r in results)
        summary.update(
            exact_match_accuracy=summary.get("exact_match", 0.0),
            changed_sq_accuracy=summary.get("changed_square_accuracy", 0.0),
            changed_sq_pm=summary.get("changed_square_accuracy_pm", 0.0),
            legal_board_rate=legal / count if count > 0 else 0.0,
            legal_board_pm=wilson_half_width(legal, count),
        )
    return summary


def summarize(rows: list[dict], scorer) -> dict:
    """Summary of one task's response rows (`scorer`: a `rewards.scorers.Scorer`). Rows with
    an `error` are excluded, not counted wrong; with no scored row the accuracy is None."""
    good = [r for r in rows if not r.get("error")]
    results = []
    for index, row in enumerate(good):
        try:
            results.append(scorer.example_metrics(row, row.get("response")))
        except (TargetError, KeyError, TypeError, ValueError) as exc:
            where = row.get("example_id") or f"row {index + 1}"
            detail = f"lacks {exc}" if isinstance(exc, KeyError) else str(exc)
            raise TargetError(f"{where}: {detail}") from None
    summary = aggregate(results, scorer.ci)
    if scorer.summary is not None and results:
        summary.update(scorer.summary(results))
    if not good:  # nothing was scored: no accuracy, rather than a score of 0
        summary.update(accuracy=None, accuracy_pm=None, accuracy_ci_lower=None)
        summary.update(accuracy_ci_upper=None)
    summary.update(
        completed=len(good),
        errors=len(rows) - len(good),
        truncated=sum(r.get("finish_reason") == "length" for r in good),
    )
    return summary
