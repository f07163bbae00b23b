"""What every benchmark script shares: the median/min-max summary and writing its result."""

from __future__ import annotations

import json
import statistics
from pathlib import Path
from typing import Any


def spread(values: list[float]) -> dict[str, float]:
    """Median and min-max of repeated measurements (these machines are noisy)."""
    return {"median": statistics.median(values), "min": min(values), "max": max(values), "n": len(values)}


def write_result(result: dict[str, Any], path: Path) -> None:
    """Write ``result`` as JSON to ``path`` (creating its folder) and print it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
