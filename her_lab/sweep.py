"""`her-lab sweep`: a grid of (variant, seed) training runs, then statistics over seeds.

    her-lab sweep FetchPickAndPlace-v4 --variants report report+future --seeds 0 1 2 --out runs/pnp

A variant is a row of ``her_lab.experiment.VARIANTS``. Each run lands in OUT/VARIANT-seedS/
(config.json with its exact `her-lab train` command, metrics.csv, checkpoint.pt, the learning
curve, train.log), and its final agent is scored on the same ``eval_episodes`` test goals as
every other run (eval seed 0), cached in final_eval.json (on PickAndPlace with the success on
the goals in the air and on the others apart). A sweep started again skips finished runs and
resumes killed ones from their last epoch. OUT/summary.json covers every finished run in OUT,
this sweep's and earlier ones': per variant, each seed's final success, their IQM with a 95%
bootstrap CI, the env steps and wall-clock to 0.9 and the machines the runs were made on;
OUT/summary.png the median success with its interquartile band over env steps.

The runs go through the experiment layer (``her_lab.experiment``): on a local Ray, one run per
core (``cpus_per_run`` = 1: one env process and one torch thread each) by default; with
``address`` on an existing Ray cluster (OUT must then be on a filesystem every node sees); with
``backend="serial"`` one after another in this machine's child processes, without Ray.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from her_lab import experiment, runs

SUMMARY = "summary.json"
PLOT = "summary.png"


def sweep(env_id: str, variants: Sequence[str], seeds: Sequence[int], out: Path, epochs: int | None = None,
          overrides: Mapping[str, Any] | None = None, address: str | None = None, cpus_per_run: int = 1,
          eval_episodes: int = 100, progress: bool = True, command: str = "", backend: str = "ray") -> dict[str, Any]:
    """Plan, check, run the grid, then write OUT/summary.json (with ``command``, the sweep's own,
    and ``commands``, every sweep's that wrote to OUT) and OUT/summary.png over every finished
    run in OUT. ExperimentError, before anything is written, for bad input."""
    from her_lab.envs import check_env_id, is_goal_env_id

    check_env_id(env_id)
    if not is_goal_env_id(env_id):
        raise experiment.ExperimentError(f"{env_id} is not a goal env: sweeps run DDPG + HER on the Fetch tasks")
    if backend not in ("ray", "serial"):
        raise experiment.ExperimentError(f"--backend {backend}: a sweep runs on ray or serial")
    jobs = experiment.plan(env_id, variants, seeds, out, epochs, overrides, cpus_per_run, eval_episodes)
    started = time.perf_counter()
    results = experiment.run_jobs(jobs, backend, address, cpus_per_run, progress)
    summary = {"command": command, **experiment.summarise(env_id, experiment.with_earlier_runs(jobs, out), out,
                                                          eval_episodes, backend)}
    before = json.loads((out / SUMMARY).read_text()) if (out / SUMMARY).exists() else {}
    earlier = before.get("commands") or ([before["command"]] if before.get("command") else [])
    summary["commands"] = list(dict.fromkeys([*earlier, command]))
    summary["failed"] = {r["name"]: r["error"] for r in results if not r["ok"]}
    summary["sweep_minutes"] = round((time.perf_counter() - started) / 60, 1)
    _write(summary, out)
    return summary


def resummarise(env_id: str, out: Path, eval_episodes: int = 100) -> dict[str, Any]:
    """Rewrite OUT/summary.json and summary.png from the finished runs in OUT, training nothing
    (after a change to how the summary is computed). Keeps the commands and times on record."""
    if not (out / SUMMARY).exists():
        raise experiment.ExperimentError(f"{out} has no {SUMMARY}: run the sweep first")
    before = json.loads((out / SUMMARY).read_text())
    if before.get("env_id") != env_id:
        raise experiment.ExperimentError(f"{out} holds a sweep of {before.get('env_id')}, not {env_id}")
    found = [experiment.job_of_run_dir(config.parent, eval_episodes) for config in sorted(out.glob("*/" + runs.CONFIG))]
    jobs = experiment.in_table_order([j for j in found if j and j.env_id == env_id and j.variant in experiment.VARIANTS])
    summary = {**{k: before[k] for k in ("command",) if k in before},
               **experiment.summarise(env_id, jobs, out, eval_episodes, before.get("backend", "ray"))}
    summary.update({k: before[k] for k in ("commands", "failed", "sweep_minutes") if k in before})
    _write(summary, out)
    return summary


def _write(summary: dict[str, Any], out: Path) -> None:
    runs.atomic_write_text(json.dumps(summary, indent=2) + "\n", out / SUMMARY)
    if summary["variants"]:
        experiment.plot_summary(summary, out, out / PLOT)


__all__ = ["PLOT", "SUMMARY", "resummarise", "sweep"]
