"""Where a grid of jobs runs: one after another here ("serial"), as Ray tasks on this machine or
a cluster ("ray"), or inside this process ("in-process", for the notebooks). Every backend
trains with the same `her-lab train` config into the same run directories, so a grid can be
started on one backend and finished on another."""

from __future__ import annotations

import dataclasses
import os
import socket
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from her_lab.experiment.jobs import Job, done_before, run_job, run_job_in_process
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
    """A host:port must accept a TCP connection: Ray itself can wait minutes."""
    if address == "auto":
        return  # (ray.init finds a local cluster or fails at once)
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise ExperimentError(f"--address {address!r}: expected HOST:PORT (e.g. 127.0.0.1:6379) or auto")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as err:
        raise ExperimentError(f"--address {address}: nothing answers there ({err.strerror or err}); start a cluster "
                              "with `ray start --head`, or leave --address out for a local Ray") from None


NODE_RETRIES = 3
"""How often a run whose Ray worker or node was lost (a crash, a preemption; not an error of the
run's own) starts again on a cluster, from its last epoch on the driver."""
STOP_GRACE_SECONDS = 15.0
"""After Ctrl+C, how long the runs get to stop and send their last epoch's files before the
driver leaves (Ray then ends the runs' workers, and a run's training process dies with its worker)."""


def run_on_ray(jobs: Sequence[Job], address: str | None = None, cpus_per_run: int = 1,
               progress: bool = True) -> list[dict[str, Any]]:
    """Every job as a Ray task needing ``cpus_per_run`` CPUs; results in completion order.

    On a cluster (``address``, HOST:PORT or auto: the sweep runs on a node of the cluster) a run
    on another node than this one is staged (``cluster.run_job_on_node``): it trains in a
    scratch folder of its node and its files reach the run directory on this machine through a
    ``RunStore`` actor here, so the nodes need no shared disk; a run whose worker or node is
    lost starts again from its last epoch here (up to ``NODE_RETRIES`` times). A run that fails
    for its own reasons fails once. Ctrl+C asks every run to stop at the end of its cycle; each
    resumes from its last epoch on this machine when the sweep is run again."""
    from tqdm import tqdm

    from her_lab.experiment.cluster import RunStore, progress_line, run_job_on_node

    if address and address.startswith("ray://"):
        raise ExperimentError(f"--address {address}: a Ray client's machine is not a node of the cluster, and "
                              "the runs' files come to the driver's node; run the sweep on a node of the cluster "
                              "with --address HOST:PORT (or auto)")
    ray = connect_ray(address)
    try:
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        driver_node = ray.get_runtime_context().get_node_id()
        here = NodeAffinitySchedulingStrategy(driver_node, soft=False)
        if address:
            alive = sum(1 for node in ray.nodes() if node["Alive"])
            print(f"sweep: Ray cluster at {address}: {alive} nodes, {ray.cluster_resources().get('CPU', 0):g} CPUs; "
                  f"each run works on its node and sends its files here (driver node {driver_node})", flush=True)
        store = ray.remote(num_cpus=0)(RunStore).options(scheduling_strategy=here).remote()
        # max_calls=1: every run in a fresh worker process, which imports her_lab as it is then;
        # max_retries counts lost workers and nodes only (a run's own errors are its result)
        task = ray.remote(num_cpus=cpus_per_run, max_retries=NODE_RETRIES if address else 0,
                          max_calls=1)(run_job_on_node)
        results: list[dict[str, Any]] = []
        with tqdm(total=len(jobs), desc="sweep", unit="run", disable=not progress, file=sys.stdout) as bar:
            pending = {}
            try:
                for job in jobs:
                    done = done_before(job)
                    if done is not None:  # (nothing to send anywhere)
                        results.append(done)
                        _report(results, len(jobs), bar, progress)
                    else:  # (absolute: a node's worker does not start where this process did)
                        absolute = dataclasses.replace(job, run_dir=job.run_dir.resolve())
                        pending[task.remote(absolute, store, driver_node if address else None)] = job
                while pending:
                    ready, _ = ray.wait(list(pending), num_returns=1, timeout=2.0)
                    if not ready:
                        bar.set_postfix_str(progress_line(ray.get(store.status.remote()), results, len(jobs)))
                        continue
                    job = pending.pop(ready[0])
                    try:
                        result = ray.get(ready[0])
                    except Exception as err:  # (a worker that died, say): the other runs go on
                        result = {"name": job.name, "ok": False, "error": f"{type(err).__name__}: {err}"}
                    results.append(result)
                    _report(results, len(jobs), bar, progress)
            except KeyboardInterrupt:
                # The runs are asked through the store (each stops its training at the end of a
                # cycle and sends its last epoch's files), not with ray.cancel: a cancel racing
                # with a task's end can abort the driver inside Ray ("Tried to complete task
                # that was not pending", seen in CI with Ray 2.61).
                store.stop.remote()
                if pending:
                    ray.wait(list(pending), num_returns=len(pending), timeout=STOP_GRACE_SECONDS)
                raise SweepStopped(len(pending)) from None
        return results
    finally:
        ray.shutdown()


class SweepStopped(KeyboardInterrupt):
    """Ctrl+C during a sweep: the runs were stopped, each resumable from its last epoch."""

    def __init__(self, stopped: int):
        super().__init__(f"stopped {stopped} run{'s' * (stopped != 1)}; each continues from its last epoch "
                         "in --out when the same `her-lab sweep` command runs again")


__all__ = ["BACKENDS", "NODE_RETRIES", "STOP_GRACE_SECONDS", "SweepStopped", "check_reachable", "connect_ray",
           "describe", "run_jobs", "run_on_ray"]
