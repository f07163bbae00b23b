"""Why a run does or does not take off: its diagnostics epoch by epoch, beside its success.

    python -m benchmarks.tools.take_off assets/diagnosis/FetchPush-v4/*-seed* --out assets/diagnosis/FetchPush-v4/take_off.png

For each run directory (metrics.csv written by `her-lab train`): test success, the share of
training episodes whose achieved goal (the object) moved 5 cm or more (``achieved_moved``),
the share of replayed rewards that say "reached" (``reached_share``), the mean and spread of
Q over the minibatches, in one figure of five panels, and a table of their means over epoch
windows. Runs that log them add two panels: the share of training episodes that lifted the
object 5 cm (``achieved_lifted``) and the share of replayed rewards that say "reached" for a
goal in the air (``air_reached_share``). ``--per-variant`` draws one line per variant (the mean
over its seeds, epoch by epoch) in a band from its lowest to its highest seed, for grids too
big to read seed by seed.
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

import numpy as np

from her_lab.experiment import variant_and_seed
from her_lab.plots import save_figure
from her_lab.runs import METRICS, read_metrics

PANELS = (("test_success", "test success (20 episodes)"), ("achieved_moved", "episodes that moved the object"),
          ("reached_share", "replayed rewards 'reached'"), ("mean_q", "mean Q"), ("q_std", "Q spread (std)"))
AIR_PANELS = (("achieved_lifted", "episodes that lifted the object"),
              ("air_reached_share", "'reached' for a goal in the air"))


def windows(rows: list[dict], size: int, panels: tuple[tuple[str, str], ...] = PANELS) -> list[dict]:
    """Means of each panel's column over consecutive windows of ``size`` epochs (epochs a
    resumed run logged before the column existed are left out of its mean)."""
    out = []
    for start in range(0, len(rows), size):
        chunk = rows[start:start + size]
        row: dict = {"epochs": f"{int(chunk[0]['epoch'])}-{int(chunk[-1]['epoch'])}"}
        for key, _ in panels:
            values = [r[key] for r in chunk if key in r and np.isfinite(r[key])]
            if values:
                row[key] = float(np.mean(values))
        out.append(row)
    return out


def variant_curves(metrics: dict[Path, list[dict]], key: str) -> dict[str, tuple[np.ndarray, ...]]:
    """Per variant (run directories named VARIANT-seedS): env steps, and the mean, lowest and
    highest of ``key`` over its seeds at each epoch that all of them logged."""
    by_variant: dict[str, list[list[dict]]] = {}
    for run, rows in metrics.items():
        by_variant.setdefault(variant_and_seed(run)[0], []).append(rows)
    curves = {}
    for variant, seeds in by_variant.items():
        n = min(len(rows) for rows in seeds)
        if n == 0 or not all(key in rows[0] for rows in seeds):
            continue
        values = np.array([[rows[i][key] for i in range(n)] for rows in seeds], dtype=float)
        steps = np.array([seeds[0][i]["env_steps"] for i in range(n)], dtype=float)
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # an epoch no seed logged the column in: NaN
            curves[variant] = (steps, np.nanmean(values, axis=0), np.nanmin(values, axis=0), np.nanmax(values, axis=0))
    return curves


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--window", type=int, default=5, help="epochs per row of the table")
    parser.add_argument("--out", type=Path, required=True, help="the figure (.png); a .json of the table beside it")
    parser.add_argument("--per-variant", action="store_true",
                        help="one line per variant (mean over its seeds) in a lowest-to-highest band")
    args = parser.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # one colour per variant (the run's name before "-seedS"), one line style per seed of it (or, with
    # --per-variant, per group of the palette's colours)
    variants = list(dict.fromkeys(variant_and_seed(run)[0] for run in args.runs))
    palette = plt.get_cmap("tab10" if len(variants) <= 10 else "tab20")

    def colour_of(variant: str) -> tuple:
        """tab20 pairs a dark and a light shade of each hue: the ten dark ones first, so that
        neighbouring variants differ in hue, not only in shade."""
        i = variants.index(variant) % palette.N
        return palette(i if palette.N == 10 else (2 * i) % 20 + i // 10)
    styles = ("-", "--", ":", "-.")
    metrics = {run: read_metrics(run / METRICS) for run in args.runs}
    logged = {key for rows in metrics.values() for key in rows[0]}
    panels = PANELS + tuple(p for p in AIR_PANELS if p[0] in logged)
    fig, axes = plt.subplots(len(panels), 1, figsize=(9.6, 1.9 * len(panels)), dpi=75, sharex=True, layout="constrained")
    table, seen = {}, {}
    for run in args.runs:
        rows = metrics[run]
        table[run.name] = windows(rows, args.window, panels)
        if args.per_variant:
            continue
        variant = variant_and_seed(run)[0]
        seen[variant] = seen.get(variant, -1) + 1
        colour, style = colour_of(variant), styles[seen[variant] % len(styles)]
        for ax, (key, _) in zip(axes, panels, strict=True):
            if key in rows[0]:
                ax.plot([r["env_steps"] for r in rows], [r[key] for r in rows], color=colour, ls=style, lw=1.2,
                        label=run.name)
    for ax, (key, title) in zip(axes, panels, strict=True):
        if args.per_variant:
            for variant, (steps, mean, low, high) in variant_curves(metrics, key).items():
                colour = colour_of(variant)
                ax.fill_between(steps, low, high, color=colour, alpha=0.15, lw=0)
                ax.plot(steps, mean, color=colour, lw=1.2, ls=styles[variants.index(variant) // palette.N % 4],
                        label=variant)
        ax.set_ylabel(title, fontsize=8)
        ax.grid(alpha=0.3)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside right upper", fontsize=7)
    axes[-1].set_xlabel("env steps")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, args.out)
    args.out.with_suffix(".json").write_text(json.dumps(table, indent=1) + "\n")
    keys = [k for k, _ in panels]
    print("run | epochs | " + " | ".join(keys))
    for name, rows in table.items():
        for row in rows:
            print(f"{name} | {row['epochs']} | " + " | ".join(f"{row.get(k, float('nan')):.3f}" for k in keys))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
