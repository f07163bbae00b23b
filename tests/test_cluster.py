"""`her-lab sweep --address` on a real multi-node Ray cluster (a head and two worker nodes on this
machine, each worker with its own scratch folder): runs spread over the nodes, their files on the
driver, and a worker node lost mid-run without losing more than the epoch in progress."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from her_lab import runs
from her_lab.experiment.cluster import NODES, Mirror, RunStore, progress_line, scratch_dir
from tests.helpers import wait_for

ROOT = Path(__file__).resolve().parents[1]
# Small runs, but with epochs long enough (20 cycles) that a run on a fast machine still spans
# several of the mirror's passes (SYNC_SECONDS): the tests below act in the middle of a run.
SMALL = ["--", "--set", "cycles=20", "--set", "episodes_per_cycle=2", "--set", "n_batches=5", "--set", "batch_size=64",
         "--set", "test_episodes=2"]


# --------------------------------------------------------------------------- the parts
def test_the_mirror_sends_resume_states_before_the_checkpoint_and_deletes_last(tmp_path):
    local = tmp_path / "run"
    local.mkdir()
    sent: list[tuple[str, str]] = []
    mirror = Mirror(local, lambda name, data: sent.append(("put", name)), lambda name: sent.append(("remove", name)))
    for name in ("metrics.csv", runs.CHECKPOINT, "resume_state-0001.pt", "train.log"):
        (local / name).write_text(name)
    (local / "metrics.csv.tmp").write_text("half written")
    assert mirror.sync()
    assert sent == [("put", "resume_state-0001.pt"), ("put", runs.CHECKPOINT), ("put", "metrics.csv"),
                    ("put", "train.log")]
    sent.clear()
    assert mirror.sync() and sent == []  # nothing changed: nothing sent
    (local / "resume_state-0002.pt").write_text("epoch 2")
    (local / runs.CHECKPOINT).write_text("epoch 2, names resume_state-0002.pt")
    (local / "resume_state-0001.pt").unlink()
    mirror.sync()
    assert sent == [("put", "resume_state-0002.pt"), ("put", runs.CHECKPOINT), ("remove", "resume_state-0001.pt")]


def test_a_mirror_pass_stops_when_training_writes_the_next_epoch_under_it(tmp_path):
    """The listing saw epoch 1; while the resume state is sent, training writes epoch 2 (a new
    resume state, the checkpoint naming it, the old state deleted). The pass must not send
    checkpoint 2 without resume state 2, nor delete resume state 1: the driver keeps epoch 1
    whole, and the next pass brings epoch 2 whole."""
    local = tmp_path / "run"
    local.mkdir()
    (local / "resume_state-0001.pt").write_text("state 1")
    (local / runs.CHECKPOINT).write_text("checkpoint 1")
    driver: dict[str, str] = {}

    def put(name: str, data: bytes) -> None:
        driver[name] = data.decode()
        if name == "resume_state-0001.pt" and not (local / "resume_state-0002.pt").exists():  # epoch 2 lands now
            (local / "resume_state-0002.pt").write_text("state 2")
            runs.atomic_write_text("checkpoint 2", local / runs.CHECKPOINT)
            (local / "resume_state-0001.pt").unlink()

    mirror = Mirror(local, put, lambda name: driver.pop(name))
    assert not mirror.sync()
    assert driver == {"resume_state-0001.pt": "state 1"}  # (checkpoint 2 read, but not sent)
    assert mirror.sync()
    assert driver == {"resume_state-0002.pt": "state 2", runs.CHECKPOINT: "checkpoint 2"}


def test_the_store_writes_the_run_directory_and_records_each_node(tmp_path):
    store, run_dir = RunStore(), tmp_path / "out" / "default-seed0"
    assert store.files(str(run_dir)) == {}
    store.put(str(run_dir), "metrics.csv", b"epoch\n1\n")
    store.started(str(run_dir), "node-a" * 4, "host")
    store.started(str(run_dir), "node-b" * 4, "host")  # (started again elsewhere)
    assert store.files(str(run_dir)) == {"metrics.csv": b"epoch\n1\n"}  # nodes.json stays on the driver
    assert [n["node_id"] for n in json.loads((run_dir / NODES).read_text())] == ["node-a" * 4, "node-b" * 4]
    store.remove(str(run_dir), "metrics.csv")
    assert not (run_dir / "metrics.csv").exists()
    store.ended(str(run_dir), ok=True)
    assert store.status() == {"default-seed0": {"status": "done", "node_id": "node-b" * 4}}


def test_files_reach_the_driver_naming_its_run_directory_not_the_nodes(tmp_path):
    """config.json, train.log and the checkpoint's command name the driver's run directory."""
    import io

    import torch

    from her_lab.experiment.cluster import with_driver_paths

    node, driver = "/tmp/her_lab-scratch/abc/1f2e/default-seed0", "/home/me/out/default-seed0"
    command = f"her-lab train FetchReach-v4 --seed 0 --run-dir {node} --force"
    for name in (runs.CONFIG, "train.log"):
        assert with_driver_paths(name, command.encode(), node, driver) == command.replace(node, driver).encode()
    buf = io.BytesIO()
    torch.save({"command": command, "agent": {"w": torch.arange(3.0)}}, buf)
    ckpt = torch.load(io.BytesIO(with_driver_paths(runs.CHECKPOINT, buf.getvalue(), node, driver)), weights_only=True)
    assert ckpt["command"] == command.replace(node, driver) and torch.equal(ckpt["agent"]["w"], torch.arange(3.0))
    assert with_driver_paths(runs.METRICS, command.encode(), node, driver) == command.encode()  # (data, untouched)


def test_the_progress_line_says_which_runs_run_where():
    state = {"a-seed0": {"status": "running", "node_id": "abcdef123"}, "a-seed1": {"status": "running", "node_id": "x"},
             "a-seed2": {"status": "done"}}
    results = [{"name": "a-seed1", "ok": False}, {"name": "a-seed2", "ok": True}]  # a-seed1's task raised
    assert progress_line(state, results, total=5) == "1 running (a-seed0 on abcdef), 2 queued, 1 done, 1 failed"


class _FakeActor:
    """A stand-in for a Ray actor handle: ``handle.method.remote(*args)`` gives an object whose
    ``future()`` holds the method's result, as ``cluster.call`` expects."""

    def __init__(self, obj: object):
        self._obj = obj

    def __getattr__(self, name: str):
        import concurrent.futures
        import types

        method = getattr(self._obj, name)

        def remote(*args):
            future = concurrent.futures.Future()
            future.set_result(method(*args))
            return types.SimpleNamespace(future=lambda: future)

        return types.SimpleNamespace(remote=remote)


def test_a_run_learns_of_ctrl_c_through_the_store():
    """``stop_when_asked``'s event stays clear until the driver's store says stop, then is set."""
    import time

    from her_lab.experiment.cluster import stop_when_asked

    store = RunStore()
    with stop_when_asked(_FakeActor(store), every=0.05) as stop:
        time.sleep(0.3)
        assert not stop.is_set()
        store.stop()
        assert stop.wait(timeout=5)
    assert store.stop_requested()


@pytest.mark.slow
def test_a_run_asked_to_stop_ends_at_a_cycle_with_its_checkpoint_intact(tmp_path):
    """``run_job(job, stop)``: once ``stop`` is set, the training process gets a Ctrl+C, stops
    at the end of its cycle and exits 130; the last epoch's checkpoint resumes."""
    from her_lab.experiment import plan, run_job

    job, = plan("FetchReach-v4", ["default"], [0], tmp_path / "out", epochs=200, eval_episodes=2,
                overrides={"cycles": 20, "episodes_per_cycle": 2, "n_batches": 5, "batch_size": 64, "test_episodes": 2})
    stop = threading.Event()
    threading.Thread(target=lambda: wait_for(lambda: (job.run_dir / runs.CHECKPOINT).exists(), timeout=300,
                                             interval=0.1) and stop.set(), daemon=True).start()
    result = run_job(job, stop)
    assert stop.is_set() and not result["ok"] and result["error"].startswith("exit 130"), result
    epochs = len(runs.read_metrics(job.run_dir / runs.METRICS))
    assert 1 <= epochs < 200 and runs.load_checkpoint(job.run_dir)["progress"]["epoch"] == epochs
    assert "--resume continues from epoch" in (job.run_dir / "train.log").read_text()


def test_a_ray_client_address_is_refused_before_anything_runs(tmp_path):
    from her_lab.experiment import ExperimentError, plan
    from her_lab.experiment.backends import run_on_ray

    jobs = plan("FetchReach-v4", ["default"], [0], tmp_path / "out")
    with pytest.raises(ExperimentError, match="run the sweep on a node of the cluster"):
        run_on_ray(jobs, address="ray://127.0.0.1:10001")
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- a real cluster
@pytest.fixture
def cluster(tmp_path, monkeypatch):
    """A head (no CPUs: it runs no training) and two worker nodes of one CPU each."""
    ray_utils = pytest.importorskip("ray.cluster_utils")
    monkeypatch.setenv("HER_LAB_SCRATCH", str(tmp_path / "scratch"))  # (the nodes inherit it; one folder per node)
    c = ray_utils.Cluster(initialize_head=True, head_node_args={"num_cpus": 0})
    workers = [c.add_node(num_cpus=1) for _ in range(2)]
    c.wait_for_nodes()
    try:
        yield c, workers
    finally:
        c.shutdown()


def _sweep(out: Path, epochs: int, *where: str, seeds: tuple[str, ...] = ("0", "1")) -> list[str]:
    return [sys.executable, "-m", "her_lab.cli", "sweep", "FetchReach-v4", "--variants", "default", "--seeds", *seeds,
            "--epochs", str(epochs), "--out", str(out), "--eval-episodes", "2", "--no-progress", *where, *SMALL]


def _nodes(run_dir: Path) -> list[str]:
    return [n["node_id"] for n in json.loads((run_dir / NODES).read_text())]


LOST_EPOCHS = 10


@pytest.mark.slow
def test_a_sweep_spreads_over_the_nodes_and_a_lost_node_loses_at_most_an_epoch(cluster, tmp_path):
    """Runs on both worker nodes, their files on the driver; a worker node lost mid-run."""
    c, workers = cluster
    worker_ids = {w.node_id for w in workers}

    # A grid of two runs, one on each worker node; the node of one is killed once that run's
    # first epoch has reached the driver. The run starts again on the other node from its last epoch.
    out = tmp_path / "lost"
    proc = subprocess.Popen(_sweep(out, LOST_EPOCHS, "--address", c.address), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            cwd=ROOT)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    try:
        assert wait_for(lambda: any("driver node" in line for line in lines), timeout=120), "".join(lines)
        driver = next(line for line in lines if "driver node" in line).rsplit("driver node ", 1)[1].strip(" )\n")

        def victim() -> Path | None:  # a run on a worker node that is not the driver's, one epoch on the driver
            for run_dir in out.glob("default-seed*"):
                try:
                    node = _nodes(run_dir)[-1]
                    rows = runs.read_metrics(run_dir / runs.METRICS)
                except (OSError, ValueError):
                    continue
                if node != driver and node in worker_ids and 1 <= len(rows) < LOST_EPOCHS:
                    return run_dir
            return None

        assert wait_for(lambda: victim() is not None, timeout=300, interval=0.2), "".join(lines)
        killed = victim()
        node = _nodes(killed)[-1]
        c.remove_node(next(w for w in workers if w.node_id == node), allow_graceful=False)
        proc.wait(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
        reader.join(timeout=10)
    log = "".join(lines)
    assert proc.returncode == 0, log
    assert "2 CPUs; each run works on its node" in log
    assert {_nodes(out / f"default-seed{s}")[0] for s in (0, 1)} == worker_ids  # one run per worker node at first
    for run_dir in out.glob("default-seed*"):  # every file on the driver, nothing left in the nodes' scratch
        assert {runs.CONFIG, runs.METRICS, runs.CHECKPOINT, runs.CURVE, "train.log", "final_eval.json"} <= {
            p.name for p in run_dir.iterdir()}
    survivor = scratch_dir(next(i for i in worker_ids if i != node))  # (the killed node could not clean up)
    assert not [p for p in survivor.rglob("*") if p.is_file()]
    assert _nodes(killed)[0] == node and len(_nodes(killed)) == 2 and _nodes(killed)[1] != node, log
    train_log = (killed / "train.log").read_text()
    assert any(line.endswith("--resume") for line in train_log.splitlines())
    assert "no replay buffer state" not in train_log  # resumed with its buffer, not only its weights
    assert str(tmp_path / "scratch") not in train_log + (killed / runs.CONFIG).read_text()  # the driver's path
    assert str(killed) in (killed / runs.CONFIG).read_text()
    assert f"--run-dir {killed} " in runs.load_checkpoint(killed)["command"]
    rows = runs.read_metrics(killed / runs.METRICS)
    assert [r["epoch"] for r in rows] == [float(e) for e in range(1, LOST_EPOCHS + 1)]  # each epoch once
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failed"] == {} and summary["variants"]["default"]["seeds"] == [0, 1]

    # The resumed run equals a run never interrupted (same command and seed, this machine).
    clean = tmp_path / "clean"
    seed = killed.name.rpartition("-seed")[2]
    again = subprocess.run(_sweep(clean, LOST_EPOCHS, "--backend", "serial", seeds=(seed,)), capture_output=True, text=True,
                           timeout=600, cwd=ROOT)
    assert again.returncode == 0, again.stdout + again.stderr
    reference = runs.read_metrics(clean / killed.name / runs.METRICS)
    for got, want in zip(rows, reference, strict=True):
        assert {k: v for k, v in got.items() if k != "wall_time"} == {k: v for k, v in want.items() if k != "wall_time"}
    reference_final = json.loads((clean / killed.name / "final_eval.json").read_text())
    assert json.loads((killed / "final_eval.json").read_text())["success_rate"] == reference_final["success_rate"]


def _ctrl_c_once_a_run_checkpointed(out: Path, *where: str) -> tuple[int, str]:
    """A sweep of 6 epochs, SIGINT once a run's first checkpoint is in ``out``: its exit code and stderr."""
    import signal

    proc = subprocess.Popen(_sweep(out, 6, *where), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert wait_for(lambda: any(out.glob("*/" + runs.CHECKPOINT)), timeout=300, interval=0.2), "no run checkpointed"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, err


@pytest.mark.slow
def test_ctrl_c_on_a_cluster_stops_the_staged_runs_and_their_files_reach_the_driver(cluster, tmp_path):
    """The runs on the worker nodes get the driver's Ctrl+C: each stops at the end of a cycle, and
    its train.log saying so (sent after the run ended) is on the driver."""
    c, _ = cluster
    out = tmp_path / "grid"
    code, err = _ctrl_c_once_a_run_checkpointed(out, "--address", c.address)
    assert code == 130, err
    logs = [(d / "train.log").read_text() for d in out.glob("default-seed*") if (d / runs.CHECKPOINT).exists()]
    assert logs and all("--resume continues from epoch" in log for log in logs), logs


@pytest.mark.slow
def test_ctrl_c_stops_the_sweep_and_every_run_resumes(tmp_path):
    """SIGINT to the sweep (a local Ray): exit 130 saying how to go on; the same command then
    resumes each stopped run from its last epoch."""
    out = tmp_path / "grid"
    code, err = _ctrl_c_once_a_run_checkpointed(out)
    assert code == 130, err
    assert "each continues from its last epoch in --out when the same `her-lab sweep` command runs again" in err
    stopped = [d for d in out.glob("default-seed*") if (d / runs.CHECKPOINT).exists()]
    assert stopped and not (out / "summary.json").exists()
    done = subprocess.run(_sweep(out, 6), capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert done.returncode == 0, done.stdout + done.stderr
    for run_dir in stopped:
        assert any(line.endswith("--resume") for line in (run_dir / "train.log").read_text().splitlines())
        assert [r["epoch"] for r in runs.read_metrics(run_dir / runs.METRICS)] == [float(e) for e in range(1, 7)]


@pytest.mark.slow
def test_a_run_waiting_on_the_store_keeps_its_cpu(tmp_path):
    """Two one-CPU tasks on a one-CPU Ray, each waiting on the store through ``call`` (as a run
    does when it starts and sends files): the second starts only after the first has ended."""
    ray = pytest.importorskip("ray")
    from her_lab.experiment.cluster import call

    class SlowStore:
        def started(self) -> float:
            import time
            time.sleep(6.0)  # (long enough for Ray to start a queued task, were the CPU lent)
            return time.time()

    def run() -> tuple[float, float]:
        import time
        begun = time.time()
        call(store.started)
        return begun, time.time()

    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    try:
        store = ray.remote(num_cpus=0)(SlowStore).remote()
        task = ray.remote(num_cpus=1, max_calls=1)(run)
        first, second = sorted(ray.get([task.remote(), task.remote()]))
    finally:
        ray.shutdown()
    assert second[0] >= first[1], (first, second)
