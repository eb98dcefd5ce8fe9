"""What every benchmark script shares: a nearest-rank percentile and the Markdown report's
output (printed, and written where ``--out`` names a file)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path


def nearest_rank(values: Sequence[float], fraction: float) -> float:
    """The value at ``fraction`` (0.95 for p95) of the sorted values, NaN ignored; NaN if none.
    With few values this is the largest one, never an interpolation between two."""
    ordered = sorted(v for v in values if not math.isnan(v))
    if not ordered:
        return math.nan
    return ordered[min(len(ordered) - 1, int(fraction * len(ordered)))]


def emit(lines: list[str], out: Path | None) -> None:
    """Print the report and write it to ``out`` when one is given."""
    text = "\n".join(lines).rstrip("\n") + "\n"
    print(text)
    if out is not None:
        out.write_text(text, encoding="utf-8")
