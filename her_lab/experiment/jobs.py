"""Jobs: one (env, variant, seed) training run, its run directory and its final evaluation.

A ``Job`` carries the run's whole config; ``train_command`` is the `her-lab train` command
that makes that config (the preset's name and a `--set` for every field that differs), so
every backend runs, and every run directory records, a command a reader can type again.
``plan`` lays a grid of jobs out as OUT/VARIANT-seedS/.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from her_lab import runs
from her_lab.config import HERConfig, config_from_dict
from her_lab.experiment.variants import (
    VARIANTS,
    ExperimentError,
    build_config,
    changed_fields,
    field_text,
    replace_fields,
)

TRAIN_LOG = "train.log"
DO_NOTHING = "do_nothing.json"


@dataclass(frozen=True)
class Job:
    """One training run: ``config`` trained on ``env_id`` with ``seed`` into ``run_dir``, its
    final agent then scored on ``eval_episodes`` test goals (eval seed 0; 0: not scored).
    ``preset`` is the preset ``config`` was built from (its command names it)."""

    env_id: str
    variant: str
    seed: int
    run_dir: Path
    config: HERConfig
    preset: str = "fast"
    eval_episodes: int = 100

    @property
    def name(self) -> str:
        return f"{self.variant}-seed{self.seed}"

    @property
    def epochs(self) -> int:
        return self.config.epochs


def run_dir_of(out: Path, variant: str, seed: int) -> Path:
    return Path(out) / f"{variant}-seed{seed}"


def variant_and_seed(run_dir: Path) -> tuple[str, int | None]:
    """``run_dir_of``'s inverse: OUT/VARIANT-seedS -> (VARIANT, S); (its name, None) for any other folder."""
    name, sep, seed = Path(run_dir).name.rpartition("-seed")
    return (name, int(seed)) if sep and seed.isdigit() else (Path(run_dir).name, None)


def layout_changes(cpus_per_run: int | None) -> dict[str, int]:
    """A run on ``cpus_per_run`` cores: that many env processes and torch threads (None: the preset's)."""
    return {} if cpus_per_run is None else {"workers": cpus_per_run, "torch_threads": cpus_per_run}


def plan(env_id: str, variants: Sequence[str], seeds: Sequence[int], out: Path, epochs: int | None = None,
         overrides: Mapping[str, Any] | None = None, cpus_per_run: int | None = 1,
         eval_episodes: int = 100) -> list[Job]:
    """The grid, seed-major (a grid stopped part-way still covers every variant once), each run
    the variant's config with ``overrides``, the layout for ``cpus_per_run`` cores and ``epochs``
    (default: the preset's) applied. ExperimentError for an unknown variant, a repeated seed or
    an OUT holding another env's runs; nothing is written."""
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        raise ExperimentError(f"unknown variant{'s' * (len(unknown) > 1)} {', '.join(unknown)}; "
                              f"choose from {', '.join(VARIANTS)}")
    for name, values in (("variant", variants), ("seed", seeds)):
        repeated = sorted({v for v in values if list(values).count(v) > 1}, key=str)
        if repeated:
            raise ExperimentError(f"{name} {', '.join(map(str, repeated))} given twice; list each once")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ExperimentError(f"--out {out} is a file; give a folder")
    for config in sorted(out.glob("*/" + runs.CONFIG)) if out.is_dir() else []:
        other = runs.run_env_id(config.parent)
        if other != env_id:
            raise ExperimentError(f"--out {out} holds runs of {other} ({config.parent.name}), not {env_id}; "
                                  "give each env its own --out")
    changes = {**dict(overrides or {}), **layout_changes(cpus_per_run), **({"epochs": epochs} if epochs else {})}
    configs = {v: VARIANTS[v].config(env_id, changes) for v in variants}
    return [Job(env_id, v, s, run_dir_of(out, v, s), configs[v], VARIANTS[v].preset, eval_episodes)
            for s in seeds for v in variants]


def job_of_run_dir(run_dir: Path, eval_episodes: int = 100) -> Job | None:
    """The Job that made an existing OUT/VARIANT-seedS run directory (its config from config.json),
    or None for a folder that is not such a run."""
    name, seed = variant_and_seed(run_dir)
    if seed is None or not (Path(run_dir) / runs.CONFIG).exists():
        return None
    meta = runs.read_config(run_dir)
    if meta.get("algo") != "her":
        return None
    preset = VARIANTS[name].preset if name in VARIANTS else "fast"
    return Job(meta["env_id"], name, seed, Path(run_dir), config_from_dict("her", meta["config"]), preset,
               eval_episodes)


# --------------------------------------------------------------------------- one run
def train_args(job: Job) -> list[str]:
    """The `her-lab train` flags that make ``job.config`` from its preset (epochs apart)."""
    base = build_config(job.env_id, job.preset, algo="her")
    changes = changed_fields(job.config, base)
    changes.pop("epochs", None)
    preset = ["--preset", job.preset] if job.preset != "fast" else []
    return [*preset, *(arg for name, value in changes.items() for arg in ("--set", f"{name}={field_text(value)}"))]


def train_command(job: Job) -> list[str]:
    """The job's `her-lab train` command: resumes a run that has a checkpoint, else starts afresh."""
    resume = ["--resume"] if (job.run_dir / runs.CHECKPOINT).exists() else ["--force"]
    return ["her-lab", "train", job.env_id, *train_args(job), "--seed", str(job.seed), "--epochs", str(job.epochs),
            "--run-dir", str(job.run_dir), "--no-progress", *resume]


def finished(job: Job) -> dict[str, Any] | None:
    """The run's final evaluation if it finished its epochs and was scored, else None; for a job
    scored on no test goals (``eval_episodes`` 0), {} once its epochs are done. (runs.final_eval
    and runs.is_finished: the one definition of a finished run.)"""
    if job.eval_episodes == 0:
        return {} if runs.is_finished(job.run_dir, job.epochs) else None
    return runs.final_eval(job.run_dir, job.eval_episodes, job.epochs)


def done_before(job: Job) -> dict[str, Any] | None:
    """The result of a job that was trained and scored before (``finished``), else None: the
    one answer every backend gives for a run it has nothing left to do for."""
    done = finished(job)
    if done is None:
        return None
    return {"name": job.name, "ok": True, "final_success": done.get("success_rate"), "skipped": True}


def run_job(job: Job, stop: threading.Event | None = None) -> dict[str, Any]:
    """Train (or resume) one run with its `her-lab train` command in a child process (its output
    in run_dir/train.log), then score its final agent. Returns {"name", "ok", "final_success" or
    "error"}; never raises for a failed run: the other runs of a grid go on. Once ``stop`` is set
    the child gets a Ctrl+C: it stops at the end of its cycle, its last epoch checkpointed."""
    done = done_before(job)
    if done is not None:
        return done
    job.run_dir.mkdir(parents=True, exist_ok=True)
    cmd = train_command(job)
    env = dict(os.environ, OMP_NUM_THREADS=os.environ.get("OMP_NUM_THREADS", "1"))
    with open(job.run_dir / TRAIN_LOG, "a") as log:
        log.write(" ".join(cmd) + "\n")
        log.flush()
        with subprocess.Popen([sys.executable, "-m", "her_lab.cli", *cmd[1:]], stdout=log, stderr=subprocess.STDOUT,
                              env=env, preexec_fn=_die_with_parent_hook()) as child:
            code = _wait(child, stop)
    if code != 0:
        tail = (job.run_dir / TRAIN_LOG).read_text().strip().splitlines()[-1:]
        return {"name": job.name, "ok": False, "error": f"exit {code}: {' '.join(tail)}"}
    return _scored(job)


def _wait(child: subprocess.Popen, stop: threading.Event | None) -> int:
    """The child's exit code, with SIGINT sent to it once when ``stop`` is set; killed if this
    process is interrupted while it waits (as ``subprocess.run`` does)."""
    try:
        while True:
            try:
                return child.wait(timeout=0.5)
            except subprocess.TimeoutExpired:
                if stop is not None and stop.is_set() and child.returncode is None:
                    child.send_signal(signal.SIGINT)
                    stop = None  # (once: a second Ctrl+C would stop it mid-cycle)
    except BaseException:
        child.kill()
        raise


def _die_with_parent_hook() -> Any:
    """(Linux) A function for the child to call between fork and exec: SIGKILL when the process
    that started the run dies, so a run whose Ray worker or node was lost stops instead of
    training on unseen. Looked up here, in the parent: the child only calls it."""
    if sys.platform != "linux":
        return None
    import ctypes

    prctl, kill, parent = ctypes.CDLL(None, use_errno=True).prctl, int(signal.SIGKILL), os.getpid()

    def hook() -> None:  # (between fork and exec: a syscall and a comparison, nothing that takes a lock)
        prctl(1, kill)  # PR_SET_PDEATHSIG
        if os.getppid() != parent:  # the parent died before prctl took effect
            os._exit(1)

    return hook


def run_job_in_process(job: Job, sampler: Any = None, progress: bool = False) -> dict[str, Any]:
    """``run_job`` in this process (train_her called directly), for the notebooks: ``sampler``
    replaces the relabelling sampler (``train_her(..., sampler=)``), and errors are raised, not
    reported, so a learner sees the traceback. The result also holds the run's metrics rows."""
    from her_lab.train_her import train_her

    done = done_before(job)
    if done is not None:  # (trained and scored before: nothing to do again)
        return {**done, "metrics": runs.read_metrics(job.run_dir / runs.METRICS)}
    resume = runs.prepare_run_dir(job.run_dir, resume=(job.run_dir / runs.CHECKPOINT).exists(), force=True)
    command = " ".join(train_command(job))
    if sampler is not None:  # (no command makes a learner's sampler: say so)
        command += f"  # in-process, with the sampler {getattr(sampler, '__name__', type(sampler).__name__)}"
    cfg = job.config if not resume else replace_fields(
        config_from_dict("her", runs.read_config(job.run_dir)["config"]), {"epochs": job.epochs})
    train_her(job.env_id, cfg, job.seed, job.run_dir, resume, progress, command=command, sampler=sampler)
    result = _scored(job)
    result["metrics"] = runs.read_metrics(job.run_dir / runs.METRICS)
    return result


def _scored(job: Job) -> dict[str, Any]:
    if job.eval_episodes == 0:
        return {"name": job.name, "ok": True, "final_success": None}
    try:
        return {"name": job.name, "ok": True, "final_success": evaluate_final(job)["success_rate"]}
    except Exception as err:  # the run is kept: the next grid scores it again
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


def do_nothing(env_id: str, out: Path, episodes: int) -> dict[str, Any]:
    """The all-zero action's scores on the same test goals (eval seed 0): the level a run must
    clear to have learned anything, with its success on the goals in the air and on the others
    where the task has both; cached in OUT/do_nothing.json."""
    from her_lab.envs import air_goal_rest_height
    from her_lab.evaluate import goal_height_split, goal_scores, zero_action_test_episodes

    cache = Path(out) / DO_NOTHING
    if cache.exists():
        cached = json.loads(cache.read_text())
        split_known = "air_goals" in cached or air_goal_rest_height(env_id) is None
        if cached["episodes"] == episodes and split_known:
            return cached
    scores = goal_scores(env_id, zero_action_test_episodes(env_id, episodes, seed=0))
    cached = {"episodes": episodes, "seed": 0, "success_rate": scores["success_rate"], **goal_height_split(scores)}
    cache.parent.mkdir(parents=True, exist_ok=True)
    runs.atomic_write_text(json.dumps(cached) + "\n", cache)
    return cached


__all__ = ["DO_NOTHING", "TRAIN_LOG", "Job", "do_nothing", "done_before", "evaluate_final", "finished", "job_of_run_dir",
           "layout_changes", "plan", "run_dir_of", "run_job", "run_job_in_process", "train_args", "train_command",
           "variant_and_seed"]
