"""Many training runs at once: a grid of (variant, seed), each an ordinary `her-lab train`
run, as Ray tasks on this machine or on a Ray cluster, then statistics over seeds.

    her-lab sweep FetchPickAndPlace-v4 --variants report report+future --seeds 0 1 2 --out runs/pnp

A variant is a named bundle of `her-lab train` flags (``VARIANTS``). Each run lands in
OUT/VARIANT-seedS/ (config.json with its exact command, metrics.csv, checkpoint.pt, the
learning curve, train.log), and its final agent is evaluated on the same ``eval_episodes``
test goals as every other run (eval seed 0), cached in final_eval.json (on PickAndPlace with
the success on the goals in the air and on the others apart). A sweep started
again skips finished runs and resumes killed ones from their last epoch. OUT/summary.json
covers every finished run in OUT, this sweep's and earlier ones': per variant, each seed's
final success (and, on PickAndPlace, on the goals in the air and on the others), their IQM
with a 95% bootstrap CI, and the env steps and wall-clock to 0.9;
OUT/summary.png the median success with its interquartile band over env steps.

With no ``--address`` a local Ray runs one run per core (``cpus_per_run`` = 1: one env
process and one torch thread each). With ``--address`` the runs go to an existing cluster;
OUT must then be on a filesystem every node sees.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from her_lab import plots, runs, stats

# --------------------------------------------------------------------------- variants
_REPORT = ["--preset", "report"]
_REPORT_FOUR = [*_REPORT, "--set", "normalize=true", "--set", "networks=mlp", "--set", "hidden_sizes=256,256,256",
                "--set", "critic_weight_decay=0", "--set", "grasped_start_prob=0.5",
                "--set", "terminal_on_timeout=false"]
VARIANTS: dict[str, list[str]] = {
    # her_lab's tuned recipe (the preset) and one ingredient changed or removed
    "default": [],
    "future": ["--strategy", "future"],
    "final": ["--strategy", "final"],
    "final-k1": ["--strategy", "final", "--k", "1"],
    "episode": ["--strategy", "episode"],
    "random": ["--strategy", "random"],
    "none": ["--strategy", "none"],
    "no-normalisation": ["--no-normalize"],
    "timeouts-terminal": ["--terminal-timeouts"],
    "no-target-clip": ["--no-target-clip"],
    "no-random-actions": ["--set", "random_eps=0"],
    "no-grasped-starts": ["--set", "grasped_start_prob=0"],
    "no-action-penalty": ["--set", "action_l2=0"],
    "report-networks": ["--set", "networks=paper", "--set", "hidden_sizes=400,300", "--set", "critic_weight_decay=0.01"],
    # report-networks' two halves apart: the DDPG paper's 400-300 layout, and the critic's weight decay
    "paper-networks": ["--set", "networks=paper", "--set", "hidden_sizes=400,300"],
    "critic-weight-decay": ["--set", "critic_weight_decay=0.01"],
    "moved-half": ["--set", "moved_share=0.5"],
    # the report's recipe read literally (config preset "report") and one of her_lab's ingredients added
    "report": _REPORT,
    "report+future": [*_REPORT, "--strategy", "future", "--k", "4"],
    "report+grasped-starts": [*_REPORT, "--set", "grasped_start_prob=0.5"],
    "report+normalisation": [*_REPORT, "--set", "normalize=true"],
    "report+timeouts-not-terminal": [*_REPORT, "--set", "terminal_on_timeout=false"],
    "report+target-clip": [*_REPORT, "--set", "clip_return=true"],
    "report+random-actions": [*_REPORT, "--set", "random_eps=0.3"],
    "report+action-penalty": [*_REPORT, "--set", "action_l2=1.0"],
    "report+her-networks": [*_REPORT, "--set", "networks=mlp", "--set", "hidden_sizes=256,256,256",
                            "--set", "critic_weight_decay=0"],
    "report+gamma-0.98": [*_REPORT, "--set", "gamma=0.98"],
    "report+large-batches": [*_REPORT, "--set", "batch_size=2048"],
    # two of her_lab's ingredients that notebook 4's counts pair: grasped starts put the block in
    # the air, and `future` turns far more of those moments into goals than `final` does
    "report+grasped-starts+future": [*_REPORT, "--set", "grasped_start_prob=0.5", "--strategy", "future", "--k", "4"],
    # the four ingredients without which her_lab's recipe failed, added to the report's together:
    # is the set sufficient, with the report's `final` and with `future`?
    "report+four": _REPORT_FOUR,
    "report+four+future": [*_REPORT_FOUR, "--strategy", "future", "--k", "4"],
    # cheaper updates for the same recipe: smaller batches (and more of them), or narrower networks
    "batch-1024": ["--set", "batch_size=1024"],
    "batch-512-updates-80": ["--set", "batch_size=512", "--set", "n_batches=80"],
    "networks-2x256": ["--set", "hidden_sizes=256,256"],
}

# what each variant changes, in words (notebook 5's tables and plots label runs with these)
ABOUT: dict[str, str] = {
    "default": "the task's tuned preset",
    "future": "future goals, k = 4 (the recipe)",
    "final": "final goal only, k = 4 (report: k = 1)",
    "final-k1": "final goal only, k = 1",
    "episode": "goals from anywhere in the episode",
    "random": "goals from any stored episode",
    "none": "no relabelling (DDPG on the sparse reward)",
    "no-normalisation": "the preset, without input normalisation",
    "timeouts-terminal": "the preset, time limits treated as terminal",
    "no-target-clip": "the preset, critic targets not clipped",
    "no-random-actions": "the preset, without random actions",
    "no-grasped-starts": "the preset, no episode starts grasped",
    "no-action-penalty": "the preset, without the action penalty",
    "report-networks": "the preset, with the report's 400-300 networks and weight decay",
    "paper-networks": "the preset, with the report's 400-300 networks, no weight decay",
    "critic-weight-decay": "the preset, with the report's critic weight decay (0.01)",
    "moved-half": "half of each minibatch from episodes that moved the object",
    "report": "the report's recipe, read literally",
    "report+future": "report, with future goals (k = 4) for final",
    "report+grasped-starts": "report, half the training episodes grasped",
    "report+normalisation": "report, with input normalisation",
    "report+timeouts-not-terminal": "report, time limits not terminal",
    "report+target-clip": "report, critic targets clipped",
    "report+random-actions": "report, with random actions (random_eps 0.3)",
    "report+action-penalty": "report, with the action penalty (action_l2 1)",
    "report+her-networks": "report, 3x256 networks without weight decay",
    "report+gamma-0.98": "report, gamma 0.98 for 0.99",
    "report+large-batches": "report, batches of 2048 for 128",
    "report+grasped-starts+future": "report, grasped starts and future (k = 4)",
    "report+four": "report, with normalisation, 3x256 networks, grasped starts, non-terminal time limits",
    "report+four+future": "report+four, with future goals (k = 4)",
    "batch-1024": "the preset, batches of 1024 for 2048",
    "batch-512-updates-80": "the preset, 80 updates of batch 512 per cycle for 40 of 2048",
    "networks-2x256": "the preset, with 2x256 networks for 3x256",
}

FINAL_EVAL = runs.FINAL_EVAL
TRAIN_LOG = "train.log"
SUMMARY = "summary.json"
PLOT = "summary.png"
DO_NOTHING = "do_nothing.json"
LEVEL = 0.9


class SweepError(Exception):
    """Bad input to a sweep: one line with what to do (the CLI exits 2, nothing written)."""


@dataclass(frozen=True)
class Job:
    """One (variant, seed) run of the grid."""

    env_id: str
    variant: str
    seed: int
    run_dir: Path
    train_args: tuple[str, ...]
    epochs: int | None
    eval_episodes: int

    @property
    def name(self) -> str:
        return f"{self.variant}-seed{self.seed}"


def run_dir_of(out: Path, variant: str, seed: int) -> Path:
    return out / f"{variant}-seed{seed}"


def variant_and_seed(run_dir: Path) -> tuple[str, int | None]:
    """``run_dir_of``'s inverse: OUT/VARIANT-seedS -> (VARIANT, S); (its name, None) for any other folder."""
    variant, sep, seed = run_dir.name.rpartition("-seed")
    return (variant, int(seed)) if sep and seed.isdigit() else (run_dir.name, None)


def plan(env_id: str, variants: Sequence[str], seeds: Sequence[int], out: Path, epochs: int | None = None,
         extra: Sequence[str] = (), cpus_per_run: int = 1, eval_episodes: int = 100) -> list[Job]:
    """The grid, seed-major (a sweep stopped part-way still covers every variant once).
    Raises SweepError for an unknown variant, a repeated seed or an OUT holding another env's runs."""
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        raise SweepError(f"unknown variant{'s' * (len(unknown) > 1)} {', '.join(unknown)}; "
                         f"choose from {', '.join(VARIANTS)}")
    for name, values in (("variant", variants), ("seed", seeds)):
        repeated = sorted({v for v in values if list(values).count(v) > 1}, key=str)
        if repeated:
            raise SweepError(f"{name} {', '.join(map(str, repeated))} given twice; list each once")
    if out.exists() and not out.is_dir():
        raise SweepError(f"--out {out} is a file; give a folder")
    for config in sorted(out.glob("*/" + runs.CONFIG)) if out.is_dir() else []:
        other = runs.run_env_id(config.parent)
        if other != env_id:
            raise SweepError(f"--out {out} holds runs of {other} ({config.parent.name}), not {env_id}; "
                             "give each env its own --out")
    layout = ["--set", f"workers={cpus_per_run}", "--set", f"torch_threads={cpus_per_run}"]
    return [Job(env_id, v, s, run_dir_of(out, v, s), (*VARIANTS[v], *layout, *extra), epochs, eval_episodes)
            for s in seeds for v in variants]


# --------------------------------------------------------------------------- one run
def finished(job: Job) -> dict[str, Any] | None:
    """The run's final evaluation if it finished its budget and was evaluated, else None
    (runs.final_eval: the one definition of a finished, evaluated run)."""
    return runs.final_eval(job.run_dir, job.eval_episodes, job.epochs)


def train_command(job: Job) -> list[str]:
    resume = ["--resume"] if (job.run_dir / runs.CHECKPOINT).exists() else ["--force"]
    epochs = ["--epochs", str(job.epochs)] if job.epochs is not None else []
    return ["her-lab", "train", job.env_id, *job.train_args, "--seed", str(job.seed), *epochs,
            "--run-dir", str(job.run_dir), "--no-progress", *resume]


def run_job(job: Job) -> dict[str, Any]:
    """Train (or resume) one run in a child process, then evaluate its final agent.

    Returns {"name", "ok", "final_success" or "error"}; never raises for a failed run."""
    done = finished(job)
    if done is not None:
        return {"name": job.name, "ok": True, "final_success": done["success_rate"], "skipped": True}
    job.run_dir.mkdir(parents=True, exist_ok=True)
    cmd = train_command(job)
    env = dict(os.environ, OMP_NUM_THREADS=os.environ.get("OMP_NUM_THREADS", "1"))
    with open(job.run_dir / TRAIN_LOG, "a") as log:
        log.write(" ".join(cmd) + "\n")
        log.flush()
        code = subprocess.run([sys.executable, "-m", "her_lab.cli", *cmd[1:]], stdout=log, stderr=subprocess.STDOUT,
                              env=env).returncode
    if code != 0:
        tail = (job.run_dir / TRAIN_LOG).read_text().strip().splitlines()[-1:]
        return {"name": job.name, "ok": False, "error": f"exit {code}: {' '.join(tail)}"}
    try:
        return {"name": job.name, "ok": True, "final_success": evaluate_final(job)["success_rate"]}
    except Exception as err:  # the run is kept: the next sweep evaluates it again
        return {"name": job.name, "ok": False, "error": f"evaluation failed: {type(err).__name__}: {err}"}


def evaluate_final(job: Job) -> dict[str, Any]:
    """The final agent on ``eval_episodes`` deterministic test episodes (eval seed 0: the same
    goals for every run) and, on a task with goals in the air, its success on those and on the
    others apart; cached in run_dir/final_eval.json."""
    from her_lab.evaluate import evaluate_checkpoint, goal_height_split

    ckpt = runs.load_checkpoint(job.run_dir / runs.CHECKPOINT, job.env_id)
    result = evaluate_checkpoint(ckpt, job.eval_episodes, seed=0, workers=1)
    cached = {"epoch": int(ckpt["progress"]["epoch"]), "episodes": job.eval_episodes, "seed": 0,
              "env_steps": int(ckpt["progress"]["env_steps"]), "success_rate": result["success_rate"],
              **goal_height_split(result)}
    runs.write_final_eval(job.run_dir, cached)
    return cached


def do_nothing_success(env_id: str, out: Path, episodes: int) -> float:
    """The all-zero action's success on the same test goals (eval seed 0): the level a run
    must clear to have learned anything."""
    return do_nothing(env_id, out, episodes)["success_rate"]


def do_nothing(env_id: str, out: Path, episodes: int) -> dict[str, Any]:
    """The all-zero action's scores on the same test goals (eval seed 0), with its success on
    the goals in the air and on the others where the task has both; cached in OUT/do_nothing.json."""
    from her_lab.envs import air_goal_rest_height
    from her_lab.evaluate import goal_height_split, goal_scores, zero_action_test_episodes

    cache = out / DO_NOTHING
    if cache.exists():
        cached = json.loads(cache.read_text())
        split_known = "air_goals" in cached or air_goal_rest_height(env_id) is None
        if cached["episodes"] == episodes and split_known:
            return cached
    scores = goal_scores(env_id, zero_action_test_episodes(env_id, episodes, seed=0))
    cached = {"episodes": episodes, "seed": 0, "success_rate": scores["success_rate"], **goal_height_split(scores)}
    runs.atomic_write_text(json.dumps(cached) + "\n", cache)
    return cached


# --------------------------------------------------------------------------- the grid on Ray
def connect_ray(address: str | None, num_cpus: int | None = None) -> Any:
    """``ray`` connected to a cluster at ``address``, or to a new local Ray (one CPU per core).
    SweepError, before anything is written, when Ray is missing or the cluster cannot be reached."""
    try:
        import ray
    except ImportError:
        raise SweepError("her-lab sweep runs on Ray, which is not installed. "
                         "Fix: pip install 'her_lab[sweep]' (or pip install ray)") from None
    if address:
        _check_reachable(address)
        try:
            ray.init(address=address, log_to_driver=False, logging_level="ERROR")
        except (ConnectionError, RuntimeError, ValueError) as err:
            raise SweepError(f"--address {address}: no Ray cluster answered ({err}); start one with "
                             "`ray start --head` there, or leave --address out for a local Ray") from None
    else:
        ray.init(num_cpus=num_cpus or os.cpu_count(), include_dashboard=False, log_to_driver=False,
                 logging_level="ERROR", configure_logging=False)
    return ray


def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """A host:port (or ray://host:port) must accept a TCP connection: Ray itself can wait minutes."""
    if address == "auto":
        return  # (ray.init finds a local cluster or fails at once)
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise SweepError(f"--address {address!r}: expected HOST:PORT (e.g. 127.0.0.1:6379), ray://HOST:PORT or auto")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as err:
        raise SweepError(f"--address {address}: nothing answers there ({err.strerror or err}); start a cluster "
                         "with `ray start --head`, or leave --address out for a local Ray") from None


def run_grid(jobs: Sequence[Job], address: str | None = None, cpus_per_run: int = 1,
             progress: bool = True) -> list[dict[str, Any]]:
    """Every job as a Ray task needing ``cpus_per_run`` CPUs; results in completion order."""
    from tqdm import tqdm

    ray = connect_ray(address)
    try:
        # max_calls=1: every run in a fresh worker process, which imports her_lab as it is then
        task = ray.remote(num_cpus=cpus_per_run, max_retries=0, max_calls=1)(run_job)
        pending = {task.remote(job): job for job in jobs}
        results: list[dict[str, Any]] = []
        with tqdm(total=len(jobs), desc="sweep", unit="run", disable=not progress, file=sys.stdout) as bar:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                job = pending.pop(ready[0])
                try:
                    result = ray.get(ready[0])
                except Exception as err:  # (a worker that died, say): the other runs go on
                    result = {"name": job.name, "ok": False, "error": f"{type(err).__name__}: {err}"}
                results.append(result)
                bar.update(1)
                bar.set_postfix_str(_describe(result))
                if not progress:
                    print(f"sweep: {len(results)}/{len(jobs)} {_describe(result)}", flush=True)
        return results
    finally:
        ray.shutdown()


def _describe(result: dict[str, Any]) -> str:
    if not result["ok"]:
        return f"{result['name']} FAILED ({result['error']})"
    return f"{result['name']} {'(done before) ' if result.get('skipped') else ''}success {result['final_success']:.2f}"


# --------------------------------------------------------------------------- summary
def with_earlier_runs(jobs: Sequence[Job], out: Path) -> list[Job]:
    """``jobs`` and the finished runs an earlier sweep left in OUT (same env, a known variant,
    the same number of test episodes), so that a sweep run again for more seeds or another
    variant summarises the whole folder, not only its own runs. Variants come in
    ``VARIANTS``' order whichever sweep ran them, seeds sorted."""
    if not jobs:
        return []
    known = {(j.variant, j.seed) for j in jobs}
    first = jobs[0]
    earlier = []
    for config in sorted(out.glob("*/" + runs.CONFIG)):
        variant, seed = variant_and_seed(config.parent)
        if variant not in VARIANTS or seed is None or (variant, seed) in known:
            continue
        job = Job(first.env_id, variant, seed, config.parent, tuple(VARIANTS[variant]), None, first.eval_episodes)
        if finished(job) is not None:
            earlier.append(job)
    order = list(VARIANTS)
    return sorted([*jobs, *earlier], key=lambda j: (order.index(j.variant), j.seed))


def summarise(env_id: str, jobs: Sequence[Job], out: Path, eval_episodes: int) -> dict[str, Any]:
    """summary.json's content from the run directories (finished runs only)."""
    from her_lab.evaluate import goal_height_split

    variants: dict[str, Any] = {}
    for variant in dict.fromkeys(j.variant for j in jobs):
        done = [(j, finished(j)) for j in jobs if j.variant == variant]
        done = [(j, r) for j, r in done if r is not None]
        if not done:
            continue
        rows = [runs.read_metrics(j.run_dir / runs.METRICS) for j, _ in done]
        final = [r["success_rate"] for _, r in done]
        low, high = stats.bootstrap_ci(final)
        variants[variant] = {
            "seeds": [j.seed for j, _ in done],
            "final_success": final,
            "iqm": stats.iqm(final), "ci_low": low, "ci_high": high,
            "env_steps": [r["env_steps"] for _, r in done],
            f"steps_to_{LEVEL}": [stats.steps_to_reach(m, LEVEL) for m in rows],
            f"minutes_to_{LEVEL}": [_minutes(stats.steps_to_reach(m, LEVEL, key="wall_time")) for m in rows],
            "train_args": list(done[0][0].train_args),
            "machines": _machines([j.run_dir for j, _ in done]),
        }
        split = [r for _, r in done if "air_goals" in r]
        if split:  # (None for a seed whose final_eval.json holds no split)
            variants[variant].update({"air_goals": split[0]["air_goals"],
                                      "success_air": [r.get("success_air") for _, r in done],
                                      "success_table": [r.get("success_table") for _, r in done]})
    idle = do_nothing(env_id, out, eval_episodes) if variants else {}
    return {"backend": "ray", "env_id": env_id, "eval_episodes": eval_episodes, "eval_seed": 0,
            "level": LEVEL, "steps_to_level": "first epoch whose 3-epoch mean of 20-episode tests is >= level",
            "do_nothing_success": idle.get("success_rate"),
            **({"do_nothing_by_goal_height": goal_height_split(idle)} if "air_goals" in idle else {}),
            "variants": variants}


def _machines(run_dirs: Sequence[Path]) -> list[str]:
    """The machines the runs were trained on, from their own config.json (``provenance``);
    "not recorded" for runs made before her_lab recorded it."""
    from her_lab.provenance import machine_label

    found = []
    for run_dir in run_dirs:
        meta = runs.read_config(run_dir) if (run_dir / runs.CONFIG).exists() else {}
        starts = [meta["provenance"], *meta.get("resumed_on", [])] if "provenance" in meta else []
        found += [machine_label(p) for p in starts] or ["not recorded"]
    return sorted(set(found))


def _minutes(seconds: float | None) -> float | None:
    return None if seconds is None else round(seconds / 60, 1)


def plot_summary(summary: dict[str, Any], out: Path, path: Path) -> None:
    """Median test success (20 episodes per epoch) over env steps with its interquartile band
    per variant, and each seed's final agent (100 episodes) at the end of its run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.2, 4.2), dpi=100)
    for i, (variant, s) in enumerate(summary["variants"].items()):
        curves = [runs.read_metrics(run_dir_of(out, variant, seed) / runs.METRICS) for seed in s["seeds"]]
        steps, median, q25, q75 = stats.band_over_steps(curves)
        color = f"C{i % 10}"
        label = (f"{variant}: IQM {s['iqm']:.2f} [{s['ci_low']:.2f}, {s['ci_high']:.2f}], "
                 f"{len(s['seeds'])} seed{'s' * (len(s['seeds']) > 1)}")
        ax.plot(steps, median, color=color, lw=1.6, label=label)
        ax.fill_between(steps, q25, q75, color=color, alpha=0.2, lw=0)
        ax.scatter(s["env_steps"], s["final_success"], color=color, s=14, zorder=3)
    if summary.get("do_nothing_success") is not None:
        ax.axhline(summary["do_nothing_success"], color="0.4", ls=":", lw=1, label="do nothing (zero action)")
    ax.set_xlabel("env steps")
    ax.set_ylabel("test success rate")
    ax.set_title(f"{summary['env_id']}: median over seeds, interquartile band; dots: final agents "
                 f"({summary['eval_episodes']} episodes)", fontsize=9)
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    plots.save_figure(fig, path)
    plt.close(fig)


def sweep(env_id: str, variants: Sequence[str], seeds: Sequence[int], out: Path, epochs: int | None = None,
          extra: Sequence[str] = (), address: str | None = None, cpus_per_run: int = 1, eval_episodes: int = 100,
          progress: bool = True, command: str = "") -> dict[str, Any]:
    """Plan, check, run the grid on Ray, then write OUT/summary.json (with ``command``, the
    sweep's own, and ``commands``, every sweep's that wrote to OUT) and OUT/summary.png over
    every finished run in OUT."""
    from her_lab.envs import check_env_id, is_goal_env_id

    check_env_id(env_id)
    if not is_goal_env_id(env_id):
        raise SweepError(f"{env_id} is not a goal env: sweeps run DDPG + HER on the Fetch tasks")
    jobs = plan(env_id, variants, seeds, out, epochs, extra, cpus_per_run, eval_episodes)
    started = time.perf_counter()
    results = run_grid(jobs, address, cpus_per_run, progress)
    summary = {"command": command, **summarise(env_id, with_earlier_runs(jobs, out), out, eval_episodes)}
    before = json.loads((out / SUMMARY).read_text()) if (out / SUMMARY).exists() else {}
    earlier = before.get("commands") or ([before["command"]] if before.get("command") else [])
    summary["commands"] = list(dict.fromkeys([*earlier, command]))
    summary["failed"] = {r["name"]: r["error"] for r in results if not r["ok"]}
    summary["sweep_minutes"] = round((time.perf_counter() - started) / 60, 1)
    runs.atomic_write_text(json.dumps(summary, indent=2) + "\n", out / SUMMARY)
    if summary["variants"]:
        plot_summary(summary, out, out / PLOT)
    return summary


def resummarise(env_id: str, out: Path, eval_episodes: int = 100) -> dict[str, Any]:
    """Rewrite OUT/summary.json and summary.png from the finished runs in OUT, training nothing
    (after a change to how the summary is computed). Keeps the commands and times on record."""
    if not (out / SUMMARY).exists():
        raise SweepError(f"{out} has no {SUMMARY}: run the sweep first")
    before = json.loads((out / SUMMARY).read_text())
    if before.get("env_id") != env_id:
        raise SweepError(f"{out} holds a sweep of {before.get('env_id')}, not {env_id}")
    probe = Job(env_id, "default", -1, out / "none", (), None, eval_episodes)
    jobs = [j for j in with_earlier_runs([probe], out) if j is not probe]
    summary = {**{k: before[k] for k in ("command",) if k in before}, **summarise(env_id, jobs, out, eval_episodes)}
    summary.update({k: before[k] for k in ("commands", "failed", "sweep_minutes") if k in before})
    for variant, entry in summary["variants"].items():  # the flags the runs were made with, layout included
        entry["train_args"] = before.get("variants", {}).get(variant, entry).get("train_args", entry["train_args"])
    runs.atomic_write_text(json.dumps(summary, indent=2) + "\n", out / SUMMARY)
    if summary["variants"]:
        plot_summary(summary, out, out / PLOT)
    return summary


def table(summary: dict[str, Any]) -> str:
    """The summary as a markdown table: IQM [95% CI] and every seed's number."""
    def cells(values: list, fmt: Any, none: str = "never") -> str:
        return " · ".join(none if v is None else fmt(v) for v in values)

    split = any("air_goals" in s for s in summary["variants"].values())
    lines = [f"| variant | seeds | final success ({summary['eval_episodes']} episodes) | IQM [95% CI] "
             + ("| on the goals in the air | on the others " if split else "")
             + f"| env steps to {LEVEL} | minutes to {LEVEL} |", "|---|---|---|---|---|---|" + "---|---|" * split]
    for variant, s in summary["variants"].items():
        by_height = ""
        if split:
            n_air = s.get("air_goals")
            by_height = ("| - | - " if n_air is None else
                         f"| {cells(s['success_air'], '{:.2f}'.format, '-')} ({n_air}) "
                         f"| {cells(s['success_table'], '{:.2f}'.format, '-')} ({summary['eval_episodes'] - n_air}) ")
        lines.append(f"| `{variant}` | {', '.join(map(str, s['seeds']))} | {cells(s['final_success'], '{:.2f}'.format)} "
                     f"| {s['iqm']:.2f} [{s['ci_low']:.2f}, {s['ci_high']:.2f}] {by_height}"
                     f"| {cells(s[f'steps_to_{LEVEL}'], lambda v: f'{v / 1000:.0f}k')} "
                     f"| {cells(s[f'minutes_to_{LEVEL}'], '{:.1f}'.format)} |")
    if summary.get("do_nothing_success") is not None:
        idle = summary.get("do_nothing_by_goal_height")
        apart = "" if idle is None else (f" ({cells([idle['success_air']], '{:.2f}'.format, '-')} on the goals in the air, "
                                         f"{cells([idle['success_table']], '{:.2f}'.format, '-')} on the others)")
        lines.append(f"\ndo nothing (zero action) on the same test goals: {summary['do_nothing_success']:.2f}{apart}")
    return "\n".join(lines)


__all__ = ["ABOUT", "VARIANTS", "Job", "SweepError", "plan", "run_job", "run_grid", "summarise", "sweep", "table",
           "variant_and_seed", "with_earlier_runs"]
