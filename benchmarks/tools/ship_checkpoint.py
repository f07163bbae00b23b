"""Copy a trained checkpoint into assets/checkpoints/ with its provenance.

    python -m benchmarks.tools.ship_checkpoint runs/pnp-seed0/checkpoint.pt FetchPickAndPlace-v4 \
        --log runs/pnp-seed0.log

Writes assets/checkpoints/NAME.pt and, from the checkpoint's own record (so they always
match the weights), NAME/metrics.csv, NAME/config.json (with the exact command and seed),
NAME/learning_curve.png, and NAME/train.log when --log is given.
"""

from __future__ import annotations

import argparse
import re
import shutil
import sys
from pathlib import Path

from her_lab import runs
from her_lab.plots import plot_run_curve

ASSETS = Path(__file__).resolve().parents[2] / "assets" / "checkpoints"


def ship(checkpoint: Path, name: str, log: Path | None = None, dest: Path = ASSETS) -> Path:
    ckpt = runs.load_checkpoint(checkpoint)
    out = dest / name
    out.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(checkpoint, dest / f"{name}.pt")
    runs.write_metrics(ckpt["metrics"], out / runs.METRICS)
    runs.write_config({"algo": ckpt["algo"], "env_id": ckpt["env_id"], "seed": ckpt["seed"],
                       "command": ckpt["command"], "progress": ckpt["progress"], "config": ckpt["config"]},
                      out / runs.CONFIG)
    algo_name = "DDPG + HER" if ckpt["algo"] == "her" else "DDPG"
    plot_run_curve(ckpt["algo"], ckpt["metrics"], out / runs.CURVE,
                   f"{algo_name} on {ckpt['env_id']} (seed {ckpt['seed']})")
    if log is not None:
        text = log.read_text(errors="replace")
        text = re.sub(r"[^\n]*\r", "", text)  # keep only the final state of each progress-bar line
        (out / "train.log").write_text(text)
    return dest / f"{name}.pt"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("name")
    parser.add_argument("--log", type=Path, default=None)
    args = parser.parse_args(argv)
    print(ship(args.checkpoint, args.name, args.log))
    return 0


if __name__ == "__main__":
    sys.exit(main())
