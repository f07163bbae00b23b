"""Runs on the nodes of a Ray cluster that share no disk, their files on the driver.

On a cluster (``her-lab sweep --address``) a run does not write into the driver's ``--out``:
it trains in a scratch folder on the node that runs it (``scratch_dir``), and a ``Mirror``
sends each file that changed to a ``RunStore``, a Ray actor on the driver's node that writes
them into OUT/RUN/. A run that starts, or starts again after its node was lost, first fetches
what the store holds, so ``her-lab train --resume`` continues from the last epoch that reached
the driver. The resume state goes before the checkpoint that names it, and old files are
deleted last, so whatever a lost node left behind is a consistent run directory.

Each run records the nodes it ran on in OUT/RUN/nodes.json.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import socket
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from her_lab import runs
from her_lab.experiment.jobs import Job, run_job

NODES = "nodes.json"
"""OUT/RUN/nodes.json: the nodes a run ran on (a run resumed after a lost node lists two)."""
SYNC_SECONDS = 2.0
"""How often a run's changed files are sent to the driver."""
SCRATCH_ENV = "HER_LAB_SCRATCH"
"""Where a node keeps the run directories it works in (default: the system's temp folder)."""


def scratch_dir(node_id: str) -> Path:
    """This node's folder for the runs it trains: $HER_LAB_SCRATCH or the temp folder, then
    her_lab-scratch/NODE (per node: nodes of one test machine keep apart)."""
    return Path(os.environ.get(SCRATCH_ENV) or tempfile.gettempdir()) / "her_lab-scratch" / node_id[:16]


def _upload_order(name: str) -> tuple[int, str]:
    """Resume states, then the checkpoint that names one, then the rest."""
    if Path(name).match(runs.RESUME_STATES):
        return 0, name
    return (1 if name == runs.CHECKPOINT else 2), name


class Mirror:
    """Sends a local run directory's changes to the driver: ``put(name, bytes)`` for each file
    new or changed since the last ``sync`` (half-written ``*.tmp`` files skipped), then
    ``remove(name)`` for each file gone. ``known`` are the files the driver already has."""

    def __init__(self, local: Path, put: Callable[[str, bytes], None], remove: Callable[[str], None],
                 known: dict[str, tuple[int, int] | None] | None = None):
        self.local, self.put, self.remove = Path(local), put, remove
        self.seen = dict(known or {})

    def _files(self) -> dict[str, tuple[int, int] | None]:
        return {p.name: runs.file_signature(p) for p in self.local.iterdir()
                if p.is_file() and not p.name.endswith(".tmp")}

    def sync(self) -> int:
        """Send what changed; returns the number of files sent."""
        now = self._files()
        changed = sorted((name for name, sig in now.items() if self.seen.get(name) != sig), key=_upload_order)
        for name in changed:
            try:
                data = (self.local / name).read_bytes()
            except FileNotFoundError:  # (replaced or deleted since the listing: the next sync sees it)
                now.pop(name)
                continue
            self.put(name, data)
        for name in sorted(self.seen.keys() - now.keys()):
            self.remove(name)
        self.seen = now
        return len(changed)


class RunStore:
    """The driver's side: the run directories of a sweep (absolute paths on the driver's disk),
    written as the nodes send files, and what each run is doing (for the progress bar). Runs
    as a Ray actor on the driver's node."""

    def __init__(self) -> None:
        self.state: dict[str, dict[str, Any]] = {}

    def files(self, run_dir: str) -> dict[str, bytes]:
        """What the driver holds of a run (nodes.json apart): what a node starts from."""
        folder = Path(run_dir)
        if not folder.is_dir():
            return {}
        return {p.name: p.read_bytes() for p in folder.iterdir()
                if p.is_file() and p.name != NODES and not p.name.endswith(".tmp")}

    def put(self, run_dir: str, name: str, data: bytes) -> None:
        Path(run_dir).mkdir(parents=True, exist_ok=True)
        with runs.atomic_file(Path(run_dir) / name, "wb") as f:
            f.write(data)

    def remove(self, run_dir: str, name: str) -> None:
        (Path(run_dir) / name).unlink(missing_ok=True)

    def started(self, run_dir: str, node_id: str, hostname: str) -> None:
        """A run started (again) on a node: recorded in RUN_DIR/nodes.json."""
        path = Path(run_dir) / NODES
        path.parent.mkdir(parents=True, exist_ok=True)
        nodes = json.loads(path.read_text()) if path.exists() else []
        nodes.append({"node_id": node_id, "hostname": hostname,
                      "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
        runs.atomic_write_text(json.dumps(nodes, indent=1) + "\n", path)
        self.state[Path(run_dir).name] = {"status": "running", "node_id": node_id}

    def ended(self, run_dir: str, ok: bool) -> None:
        self.state.setdefault(Path(run_dir).name, {})["status"] = "done" if ok else "failed"

    def status(self) -> dict[str, dict[str, Any]]:
        return dict(self.state)


def run_job_on_node(job: Job, store: Any, staged: bool, sync_seconds: float = SYNC_SECONDS) -> dict[str, Any]:
    """``run_job`` on whichever node Ray chose (a Ray task), reporting to ``store``. ``staged``
    (a cluster without a shared disk): in a scratch copy of the run directory, fetched from
    ``store`` first and sent back to it as it changes; else in the run directory itself."""
    import ray

    node = ray.get_runtime_context().get_node_id()
    run_dir = str(job.run_dir)
    if not staged:
        ray.get(store.started.remote(run_dir, node, socket.gethostname()))
        result = run_job(job)
        ray.get(store.ended.remote(run_dir, result["ok"]))
        return {**result, "node_id": node}
    local = scratch_dir(node) / job.run_dir.parent.name / job.run_dir.name
    shutil.rmtree(local, ignore_errors=True)  # (what a killed attempt left here is older than the store's)
    local.mkdir(parents=True)
    for name, data in ray.get(store.files.remote(run_dir)).items():
        (local / name).write_bytes(data)
    ray.get(store.started.remote(run_dir, node, socket.gethostname()))
    mirror = Mirror(local, lambda name, data: ray.get(store.put.remote(run_dir, name, data)),
                    lambda name: ray.get(store.remove.remote(run_dir, name)),
                    known={p.name: runs.file_signature(p) for p in local.iterdir()})
    stop = threading.Event()

    def keep_syncing() -> None:
        while not stop.wait(sync_seconds):
            mirror.sync()

    syncer = threading.Thread(target=keep_syncing, daemon=True)
    syncer.start()
    try:
        result = run_job(dataclasses.replace(job, run_dir=local))
    finally:
        stop.set()
        syncer.join()
    mirror.sync()
    ray.get(store.ended.remote(run_dir, result["ok"]))
    shutil.rmtree(local, ignore_errors=True)
    return {**result, "node_id": node}


def progress_line(state: dict[str, dict[str, Any]], total: int, ended: int) -> str:
    """"2 running (node 1a2b3c: default-seed0; ...), 3 queued, 1 done, 0 failed"."""
    running = {run: s["node_id"] for run, s in state.items() if s.get("status") == "running"}
    failed = sum(1 for s in state.values() if s.get("status") == "failed")
    where = "; ".join(f"{run} on {node[:6]}" for run, node in sorted(running.items()))
    queued = max(0, total - ended - len(running))
    return (f"{len(running)} running{f' ({where})' if where else ''}, {queued} queued, "
            f"{ended - failed} done, {failed} failed")


__all__ = ["NODES", "SCRATCH_ENV", "SYNC_SECONDS", "Mirror", "RunStore", "progress_line", "run_job_on_node",
           "scratch_dir"]
