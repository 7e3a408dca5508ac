"""Command-line plumbing: one-line usage errors, and signals that unwind like Ctrl-C."""

from __future__ import annotations

import argparse
import signal


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is a single line on stderr (exit code 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def exit_on_signals() -> None:
    """SIGTERM and SIGHUP end the run like Ctrl-C, so temporary outputs are removed."""

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, interrupt)
