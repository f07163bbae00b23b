"""Runs on the nodes of a Ray cluster that share no disk, their files on the driver.

On a cluster (``her-lab sweep --address``) a run on a node other than the driver's does not
write into the driver's ``--out``: it trains in a scratch folder of its node (``scratch_dir``),
and a ``Mirror`` sends each file that changed to a ``RunStore``, a Ray actor on the driver's
node that writes them into OUT/RUN/. A run that starts, or starts again after its node was
lost, first fetches what the store holds, so ``her-lab train --resume`` continues from the last
epoch that reached the driver. A pass of the mirror sends the resume state before the
checkpoint that names it, gives up as soon as a file changes under it (an epoch being written)
and deletes old files last, so what the driver holds is always a run directory that resumes.

Every run, on a cluster or not, records the nodes it ran on in OUT/RUN/nodes.json.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import shutil
import socket
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from her_lab import runs
from her_lab.experiment.jobs import Job, run_job

NODES = "nodes.json"
"""OUT/RUN/nodes.json: the Ray nodes a run ran on (a run resumed after a lost node lists two)."""
SYNC_SECONDS = 2.0
"""How often a run's changed files are sent to the driver."""
STOP_POLL_SECONDS = 1.0
"""How often a run asks the driver whether the sweep was stopped (Ctrl+C)."""
SCRATCH_ENV = "HER_LAB_SCRATCH"
"""Where a node keeps the run directories it works in (default: the system's temp folder)."""


def scratch_dir(node_id: str) -> Path:
    """This node's folder for the runs it trains: $HER_LAB_SCRATCH or the temp folder, then
    her_lab-scratch/NODE (a folder per node, so that nodes sharing a machine never share one)."""
    return Path(os.environ.get(SCRATCH_ENV) or tempfile.gettempdir()) / "her_lab-scratch" / node_id[:16]


def _upload_order(name: str) -> tuple[int, str]:
    """Resume states, then the checkpoint that names one, then the rest."""
    if Path(name).match(runs.RESUME_STATES):
        return 0, name
    return (1 if name == runs.CHECKPOINT else 2), name


class Mirror:
    """Sends a local run directory's changes to the driver: ``put(name, bytes)`` for each file
    new or changed since it was last sent (half-written ``*.tmp`` files skipped), resume states
    first and the checkpoint next, then ``remove(name)`` for each file gone. ``known``: the
    local files as they were when fetched from the driver (the driver has them already)."""

    def __init__(self, local: Path, put: Callable[[str, bytes], None], remove: Callable[[str], None],
                 known: dict[str, Any] | None = None):
        self.local, self.put, self.remove = Path(local), put, remove
        self.sent: dict[str, Any] = dict(known or {})

    def _files(self) -> dict[str, Any]:
        return {p.name: runs.file_signature(p) for p in self.local.iterdir()
                if p.is_file() and not p.name.endswith(".tmp")}

    def sync(self) -> bool:
        """One pass; False if a file changed under it (training wrote the next epoch): it then
        stops before sending anything newer or deleting anything, and the next pass goes on."""
        listed = self._files()
        changed = sorted((name for name, sig in listed.items() if self.sent.get(name) != sig), key=_upload_order)
        for name in changed:
            try:
                data = (self.local / name).read_bytes()
            except FileNotFoundError:
                return False
            if runs.file_signature(self.local / name) != listed[name]:
                return False  # (what was read may be newer than the resume state just sent)
            self.put(name, data)
            self.sent[name] = listed[name]
        for name in sorted(self.sent.keys() - listed.keys()):
            self.remove(name)
            del self.sent[name]
        return True


class RunStore:
    """The driver's side: the run directories of a sweep (absolute paths on the driver's disk),
    written as the nodes send files, and what each run is doing (for the progress bar). Runs
    as a Ray actor on the driver's node."""

    def __init__(self) -> None:
        self.state: dict[str, dict[str, Any]] = {}
        self.stopping = False

    def stop(self) -> None:
        """Ctrl+C on the driver: every run is asked to stop (``stop_requested``), none to start."""
        self.stopping = True

    def stop_requested(self) -> bool:
        return self.stopping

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


def call(method: Any, *args: Any) -> Any:
    """``method.remote(*args)``'s result, for a run's task to wait on without giving up its CPUs:
    Ray lends a task's CPUs to the next queued task while the task blocks in ``ray.get`` (and
    does not take them back), so a run that waited there would let more runs start than the
    nodes have cores for; a future's ``result()`` is a plain wait that Ray does not see."""
    return method.remote(*args).future().result()


TEXT_WITH_PATHS = (runs.CONFIG, "train.log")
"""Run files that name the run directory (the command): sent with the driver's path in them."""


def with_driver_paths(name: str, data: bytes, here: str, there: str) -> bytes:
    """A run file as the driver keeps it: the node's run directory ``here`` replaced by the
    driver's ``there`` in the text files and in the checkpoint's command."""
    if name in TEXT_WITH_PATHS:
        return data.replace(here.encode(), there.encode())
    if name == runs.CHECKPOINT:
        import io

        import torch

        ckpt = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
        ckpt["command"] = str(ckpt.get("command", "")).replace(here, there)
        out = io.BytesIO()
        torch.save(ckpt, out)
        return out.getvalue()
    return data


def run_job_on_node(job: Job, store: Any, driver_node: str | None, sync_seconds: float = SYNC_SECONDS
                    ) -> dict[str, Any]:
    """``run_job`` on whichever node Ray chose (a Ray task), reporting to ``store``. On a node
    other than ``driver_node`` (a cluster; None: no cluster) it trains in a scratch copy of the
    run directory, fetched from ``store`` first and sent back to it as it changes."""
    import ray

    node = ray.get_runtime_context().get_node_id()
    run_dir = str(job.run_dir)
    if call(store.stop_requested):  # (queued when Ctrl+C came)
        return {"name": job.name, "ok": False, "error": "stopped before it started", "node_id": node}
    call(store.started, run_dir, node, socket.gethostname())
    with stop_when_asked(store) as stop:
        if driver_node is None or node == driver_node:  # (the driver's disk is this node's)
            result = run_job(job, stop)
        else:  # one folder per driver-side run directory: two sweeps' runs of the same name keep apart
            local = scratch_dir(node) / hashlib.sha1(run_dir.encode()).hexdigest()[:12] / job.run_dir.name
            try:
                result = _staged(job, store, local, sync_seconds, stop)
            finally:
                shutil.rmtree(local.parent, ignore_errors=True)
    call(store.ended, run_dir, result["ok"])
    return {**result, "node_id": node}


@contextlib.contextmanager
def stop_when_asked(store: Any, every: float = STOP_POLL_SECONDS) -> Iterator[threading.Event]:
    """An Event that is set once the driver asks the runs to stop (``RunStore.stop``), for
    ``run_job`` to pass on to its training process; the store is asked every ``every`` seconds."""
    stop, ended = threading.Event(), threading.Event()

    def watch() -> None:
        while not ended.wait(every):
            try:
                if call(store.stop_requested):
                    stop.set()
                    return
            except Exception:  # (the driver briefly unreachable: ask again; gone: Ray ends this worker)
                continue

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        yield stop
    finally:
        ended.set()
        watcher.join()


def _staged(job: Job, store: Any, local: Path, sync_seconds: float, stop: threading.Event) -> dict[str, Any]:
    """``run_job`` in ``local``, its files sent to the store every ``sync_seconds`` and once more
    at the end; ``stop`` (Ctrl+C on the driver) goes on to the run."""
    run_dir = str(job.run_dir)
    shutil.rmtree(local, ignore_errors=True)  # (what a killed attempt left here is older than the store's)
    local.mkdir(parents=True)
    for name, data in call(store.files, run_dir).items():
        (local / name).write_bytes(data)

    def put(name: str, data: bytes) -> None:
        call(store.put, run_dir, name, with_driver_paths(name, data, str(local), run_dir))

    mirror = Mirror(local, put, lambda name: call(store.remove, run_dir, name),
                    known={p.name: runs.file_signature(p) for p in local.iterdir()})
    trained, errors = threading.Event(), []

    def keep_syncing() -> None:
        while not trained.wait(sync_seconds):
            try:
                mirror.sync()
            except Exception as err:  # (the driver busy or briefly unreachable): the next pass tries again
                errors.append(err)

    syncer = threading.Thread(target=keep_syncing, daemon=True)
    syncer.start()
    try:
        result = run_job(dataclasses.replace(job, run_dir=local), stop)
    finally:
        trained.set()
        syncer.join()
        while not mirror.sync():  # the last epoch's files, whatever stopped the run
            pass
    if errors and not result["ok"]:
        result["error"] += f" (sending files to the driver failed too: {errors[-1]})"
    return result


def progress_line(state: dict[str, dict[str, Any]], results: list[dict[str, Any]], total: int) -> str:
    """"1 running (default-seed0 on 1a2b3c), 2 queued, 1 done, 0 failed": where the runs run
    (``RunStore.status``), what the finished ones gave (``results``)."""
    ended = {r["name"] for r in results}
    running = {run: s["node_id"] for run, s in state.items() if s.get("status") == "running" and run not in ended}
    failed = sum(1 for r in results if not r["ok"])
    where = "; ".join(f"{run} on {node[:6]}" for run, node in sorted(running.items()))
    queued = max(0, total - len(results) - len(running))
    return (f"{len(running)} running{f' ({where})' if where else ''}, {queued} queued, "
            f"{len(results) - failed} done, {failed} failed")


__all__ = ["NODES", "SCRATCH_ENV", "STOP_POLL_SECONDS", "SYNC_SECONDS", "TEXT_WITH_PATHS", "Mirror", "RunStore", "call",
           "progress_line", "run_job_on_node", "scratch_dir", "stop_when_asked", "with_driver_paths"]
