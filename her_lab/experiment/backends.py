"""Where a grid of jobs runs: one after another here ("serial"), as Ray tasks on this machine or
a cluster ("ray"), or inside this process ("in-process", for the notebooks). Every backend
trains with the same `her-lab train` config into the same run directories, so a grid can be
started on one backend and finished on another."""

from __future__ import annotations

import os
import socket
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from her_lab.experiment.jobs import Job, run_job, run_job_in_process
from her_lab.experiment.variants import ExperimentError

BACKENDS = ("ray", "serial", "in-process")


def run_jobs(jobs: Sequence[Job], backend: str = "ray", address: str | None = None, cpus_per_run: int = 1,
             progress: bool = True, samplers: Mapping[str, Any] | None = None) -> list[dict[str, Any]]:
    """Run every job on ``backend``; results (run_job's dicts) in completion order.
    ``samplers`` (variant name: sampler) is for the in-process backend only."""
    if backend not in BACKENDS:
        raise ExperimentError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if samplers and backend != "in-process":
        raise ExperimentError("a sampler (a Python function) runs only with the in-process backend")
    if address and backend != "ray":
        raise ExperimentError("--address is a Ray cluster's: use it with the ray backend")
    if backend == "ray":
        return run_on_ray(jobs, address, cpus_per_run, progress)
    if backend == "serial":
        return _one_after_another(jobs, run_job, progress)
    return _one_after_another(jobs, lambda job: run_job_in_process(job, (samplers or {}).get(job.variant)), progress)


def _one_after_another(jobs: Sequence[Job], run: Callable[[Job], dict[str, Any]], progress: bool
                       ) -> list[dict[str, Any]]:
    from tqdm import tqdm

    results = []
    with tqdm(total=len(jobs), desc="runs", unit="run", disable=not progress, file=sys.stdout) as bar:
        for job in jobs:
            bar.set_postfix_str(f"{job.name} running")
            results.append(run(job))
            _report(results, len(jobs), bar, progress)
    return results


def _report(results: list[dict[str, Any]], total: int, bar: Any, progress: bool) -> None:
    bar.update(1)
    bar.set_postfix_str(describe(results[-1]))
    if not progress:
        print(f"sweep: {len(results)}/{total} {describe(results[-1])}", flush=True)


def describe(result: dict[str, Any]) -> str:
    """One run's result in a few words, for the progress line."""
    if not result["ok"]:
        return f"{result['name']} FAILED ({result['error']})"
    score = "" if result.get("final_success") is None else f"success {result['final_success']:.2f}"
    return f"{result['name']} {'(done before) ' if result.get('skipped') else ''}{score}".rstrip()


# --------------------------------------------------------------------------- Ray
def connect_ray(address: str | None, num_cpus: int | None = None) -> Any:
    """``ray`` connected to a cluster at ``address``, or to a new local Ray (one CPU per core).
    ExperimentError, before anything is written, when Ray is missing or no cluster answers."""
    try:
        import ray
    except ImportError:
        raise ExperimentError("her-lab sweep runs on Ray, which is not installed. "
                              "Fix: pip install 'her_lab[sweep]' (or pip install ray), or use --backend serial") from None
    if address:
        check_reachable(address)
        try:
            ray.init(address=address, log_to_driver=False, logging_level="ERROR")
        except (ConnectionError, RuntimeError, ValueError) as err:
            raise ExperimentError(f"--address {address}: no Ray cluster answered ({err}); start one with "
                                  "`ray start --head` there, or leave --address out for a local Ray") from None
    else:
        ray.init(num_cpus=num_cpus or os.cpu_count(), include_dashboard=False, log_to_driver=False,
                 logging_level="ERROR", configure_logging=False)
    return ray


def check_reachable(address: str, timeout: float = 5.0) -> None:
    """A host:port (or ray://host:port) must accept a TCP connection: Ray itself can wait minutes."""
    if address == "auto":
        return  # (ray.init finds a local cluster or fails at once)
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise ExperimentError(f"--address {address!r}: expected HOST:PORT (e.g. 127.0.0.1:6379), ray://HOST:PORT or auto")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as err:
        raise ExperimentError(f"--address {address}: nothing answers there ({err.strerror or err}); start a cluster "
                              "with `ray start --head`, or leave --address out for a local Ray") from None


def run_on_ray(jobs: Sequence[Job], address: str | None = None, cpus_per_run: int = 1,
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
                _report(results, len(jobs), bar, progress)
        return results
    finally:
        ray.shutdown()


__all__ = ["BACKENDS", "check_reachable", "connect_ray", "describe", "run_jobs", "run_on_ray"]
