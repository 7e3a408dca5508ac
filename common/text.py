"""Text keys shared by the CaT-Bench loaders and scorers."""

from __future__ import annotations

import re

_NOT_ALNUM = re.compile(r"[^a-z0-9]")


def text_key(text: object) -> str:
    """Lowercase alphanumerics only: how CaT-Bench titles and steps are matched."""
    return _NOT_ALNUM.sub("", str(text).lower())
