"""Does one training run reproduce another bit for bit? Compare two run directories.

Every column of their metrics.csv but ``wall_time`` must be equal, epoch for epoch. (Older
runs, the shipped checkpoints' among them, wrote test success and test return as widened
float32 values, 0.15000000596 for 0.15; those two columns compare as float32.) With
``--checkpoints A B`` every tensor of the two agents (networks, targets, Adam's moments,
normalisers) must be equal too.

    python -m benchmarks.tools.compare_runs assets/checkpoints/FetchPickAndPlace-v4 runs/pnp-repro \\
        --checkpoints assets/checkpoints/FetchPickAndPlace-v4.pt runs/pnp-repro/checkpoint.pt \\
        --out benchmarks/results/reproduce_pnp.json
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch

from benchmarks.common import write_result
from her_lab.runs import METRICS, load_checkpoint, read_metrics

FLOAT32_COLUMNS = ("test_success", "test_return")  # older runs wrote these widened from float32


def _same(column: str, a: float, b: float) -> bool:
    if a == b or (np.isnan(a) and np.isnan(b)):
        return True
    return column in FLOAT32_COLUMNS and np.float32(a) == np.float32(b)


def compare_metrics(run_a: Path, run_b: Path) -> dict[str, Any]:
    """Epochs both runs have, how many of them are identical, and the first that is not."""
    rows_a, rows_b = read_metrics(run_a / METRICS), read_metrics(run_b / METRICS)
    columns = [c for c in rows_a[0] if c != "wall_time"] if rows_a else []
    identical, first_difference = 0, None
    for ra, rb in zip(rows_a, rows_b, strict=False):
        nan = float("nan")
        differing = {c: (ra.get(c), rb.get(c)) for c in columns if not _same(c, ra.get(c, nan), rb.get(c, nan))}
        identical += not differing
        if differing and first_difference is None:
            first_difference = {"epoch": int(ra["epoch"]), "columns": differing}
    return {"epochs": [len(rows_a), len(rows_b)], "identical_epochs": identical,
            "first_difference": first_difference,
            "wall_time_s": [rows[-1]["wall_time"] if rows else float("nan") for rows in (rows_a, rows_b)]}


def _tensors(state: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    if isinstance(state, dict):
        for key, value in state.items():
            yield from _tensors(value, f"{prefix}{key}.")
    else:
        yield prefix.rstrip("."), state


def compare_checkpoints(path_a: Path, path_b: Path) -> dict[str, Any]:
    """Every entry of the two agents' states, tensors compared exactly."""
    a, b = (dict(_tensors(load_checkpoint(p)["agent"])) for p in (path_a, path_b))
    differing = sorted(k for k in a.keys() | b.keys()
                       if k not in a or k not in b
                       or not (torch.equal(a[k], b[k]) if isinstance(a[k], torch.Tensor) else a[k] == b[k]))
    return {"entries": len(a), "tensors": sum(isinstance(v, torch.Tensor) for v in a.values()),
            "differing": differing, "identical": not differing}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_a", type=Path)
    parser.add_argument("run_b", type=Path)
    parser.add_argument("--checkpoints", type=Path, nargs=2, metavar=("A", "B"), default=None)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    result: dict[str, Any] = {"runs": [str(args.run_a), str(args.run_b)],
                              "metrics": compare_metrics(args.run_a, args.run_b)}
    if args.checkpoints:
        result["checkpoints"] = {"paths": [str(p) for p in args.checkpoints],
                                 **compare_checkpoints(*args.checkpoints)}
    m = result["metrics"]
    same = m["identical_epochs"] == m["epochs"][0] == m["epochs"][1] and result.get("checkpoints", {}).get("identical", True)
    result["bit_identical"] = same
    if args.out:
        write_result(result, args.out)
    print(f"{m['identical_epochs']} of {m['epochs'][1]} epochs identical"
          + (f"; checkpoints identical: {result['checkpoints']['identical']}" if args.checkpoints else "")
          + f"; wall-clock {m['wall_time_s'][0]:.0f} s and {m['wall_time_s'][1]:.0f} s")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
