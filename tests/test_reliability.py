"""Fault injection: kill training at random moments, damage checkpoints, and check nothing is lost."""

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from her_lab import runs
from her_lab.agents import load_ddpg_agent
from tests.helpers import wait_for

SMALL = ["--cycles", "2", "--set", "n_batches=5", "--set", "batch_size=64", "--set", "test_episodes=2",
         "--no-progress"]
TINY = ["--epochs", "4", "--workers", "1", *SMALL]


# Updates big enough that an epoch takes seconds even on a fast, idle machine, so that a kill can
# land inside one (with SMALL's, the 4 epochs took 4.8 s in all).
SLOW_ENOUGH = ["--set", "n_batches=80", "--set", "batch_size=1024"]


def start(run_dir: Path, resume: bool) -> subprocess.Popen:
    args = [sys.executable, "-m", "her_lab.cli", "train", "FetchReach-v4", "--seed", "4", "--run-dir", str(run_dir),
            *TINY, *SLOW_ENOUGH, *(["--resume"] if resume else [])]
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def seconds_until(path: Path, proc: subprocess.Popen, timeout: float = 300.0) -> float:
    """Seconds until PATH exists (or the process ended)."""
    t0 = time.monotonic()
    assert wait_for(lambda: path.exists() or proc.poll() is not None, timeout), f"{path} did not appear in {timeout:.0f} s"
    return time.monotonic() - t0


@pytest.mark.slow
def test_sigkill_at_random_moments_then_resume(tmp_path):
    # The kill moments are scaled to this machine's speed (its start-up and epoch time), so that
    # they land inside training and checkpoint writes on a slow machine as on a fast one.
    run_dir = tmp_path / "run"
    rng = random.Random(7)
    kills = 0
    proc = start(run_dir, resume=False)
    startup_s = seconds_until(run_dir / runs.CONFIG, proc)
    epoch_s = seconds_until(run_dir / runs.CHECKPOINT, proc)
    for round_ in range(3):
        if round_:
            proc = start(run_dir, resume=True)  # what a user does: --resume, whatever was killed
            time.sleep(startup_s)
        time.sleep(rng.uniform(0.05, 1.0) * epoch_s)
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            kills += 1
        proc.wait(timeout=60)
        runs.load_checkpoint(run_dir / runs.CHECKPOINT)  # always loadable after a kill
        rows = runs.read_metrics(run_dir / runs.METRICS)
        assert [r["epoch"] for r in rows] == list(range(1, len(rows) + 1)), "no partial or repeated rows"
    assert kills >= 1
    proc = start(run_dir, resume=True)  # finish the run
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    rows = runs.read_metrics(run_dir / runs.METRICS)
    assert [int(r["epoch"]) for r in rows] == [1, 2, 3, 4]
    ckpt = runs.load_checkpoint(run_dir / runs.CHECKPOINT, "FetchReach-v4")
    assert ckpt["progress"]["epoch"] == 4 and len(ckpt["metrics"]) == 4
    assert not list(run_dir.glob("*.tmp")), "a clean finish leaves no temporary files"


def test_bit_flipped_checkpoint_is_a_clear_error(tmp_path):
    from her_lab.config import her_preset
    from her_lab.train_her import train_her

    cfg = her_preset("FetchReach-v4").replace(epochs=1, cycles=1, episodes_per_cycle=1, workers=1, n_batches=2,
                                               batch_size=32, test_episodes=1)
    train_her("FetchReach-v4", cfg, seed=0, run_dir=tmp_path, progress=False)
    data = bytearray((tmp_path / runs.CHECKPOINT).read_bytes())
    flipped = 0
    for offset in range(0, len(data), max(1, len(data) // 64)):
        data[offset] ^= 0xFF
        flipped += 1
    bad = tmp_path / "flipped.pt"
    bad.write_bytes(bytes(data))
    with pytest.raises(runs.CheckpointError):
        runs.load_checkpoint(bad)
    assert flipped > 10
    empty = tmp_path / "empty.pt"
    empty.write_bytes(b"")
    with pytest.raises(runs.CheckpointError, match="corrupt or truncated"):
        runs.load_checkpoint(empty)


def _sigint_ignored_and_blocked() -> None:
    """How a run may start: SIGINT ignored (a shell's background job) and blocked (a child of a
    Ray worker, as a sweep's runs are). Neither must matter: the CLI restores Ctrl+C itself."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})


@pytest.mark.slow
@pytest.mark.parametrize("workers", ["1", "2"])
def test_sigint_leaves_a_usable_run(tmp_path, workers):
    """Ctrl+C reaches the trainer (not only its env workers) and stops it cleanly."""
    run_dir = tmp_path / "run"
    args = [sys.executable, "-m", "her_lab.cli", "train", "FetchReach-v4", "--seed", "4", "--run-dir", str(run_dir),
            "--epochs", "50", "--workers", workers, *SMALL]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_sigint_ignored_and_blocked)
    deadline = time.time() + 120
    while not (run_dir / runs.CHECKPOINT).exists() and time.time() < deadline:
        time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err  # 50 epochs: it cannot have finished by itself
    assert "--resume continues from epoch" in err
    assert "Traceback" not in err
    runs.load_checkpoint(run_dir / runs.CHECKPOINT)
    now = runs.load_checkpoint(run_dir / runs.INTERRUPTED)  # saved on the way out
    assert now["progress"]["epoch"] >= 1 and "interrupted_in_epoch" in now["progress"]
    assert os.path.getsize(run_dir / runs.METRICS) > 0


def test_resume_of_a_run_killed_before_its_first_checkpoint_starts_it_again(tmp_path, capsys):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / runs.CONFIG).write_text("{}")  # what a run writes first
    (run_dir / "resume_state-0001.pt.tmp").write_bytes(b"half")  # killed while writing
    assert runs.prepare_run_dir(run_dir, resume=True) is False
    assert "starting it again from the beginning" in capsys.readouterr().err
    assert not any(run_dir.iterdir())
    assert runs.prepare_run_dir(run_dir, resume=True) is False  # killed before it wrote anything
    with pytest.raises(runs.RunDirError, match="no checkpoint.pt"):
        runs.prepare_run_dir(tmp_path / "never-ran", resume=True)
    (run_dir / "notes.txt").write_text("mine")  # not a run directory: nothing is deleted
    with pytest.raises(runs.RunDirError, match="no checkpoint.pt"):
        runs.prepare_run_dir(run_dir, resume=True)
    assert (run_dir / "notes.txt").exists()


@pytest.mark.slow
def test_ctrl_c_in_a_ddpg_run_saves_the_agent(tmp_path, monkeypatch):
    import her_lab.train_ddpg as td
    from her_lab.config import ddpg_preset

    real_eval, calls = td.evaluate_ddpg, []

    def interrupted_at_the_second_evaluation(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real_eval(*args, **kwargs)

    monkeypatch.setattr(td, "evaluate_ddpg", interrupted_at_the_second_evaluation)
    cfg = ddpg_preset("fast").replace(total_steps=600, learning_starts=100, eval_every=200, eval_episodes=1,
                                      batch_size=32, hidden_sizes=(16, 16))
    with pytest.raises(runs.TrainingInterrupted, match="start again"):
        td.train_ddpg("Pendulum-v1", cfg, seed=0, run_dir=tmp_path, progress=False)
    now = runs.load_checkpoint(tmp_path / runs.INTERRUPTED, "Pendulum-v1")
    assert now["progress"]["env_steps"] == 400
    load_ddpg_agent(now)[1].close()
    assert runs.load_checkpoint(tmp_path / runs.CHECKPOINT)["progress"]["env_steps"] == 200


def test_resume_removes_partial_writes_of_a_killed_run(tmp_path):
    # a kill while the last epoch's plot was being written leaves learning_curve.png.tmp;
    # resuming (even with nothing left to train) must not keep it
    (tmp_path / runs.CHECKPOINT).write_bytes(b"stand-in")
    (tmp_path / "learning_curve.png.tmp").write_bytes(b"half a png")
    (tmp_path / "notes.txt.tmp").write_text("not a run file: kept")
    assert runs.prepare_run_dir(tmp_path, resume=True) is True
    assert not (tmp_path / "learning_curve.png.tmp").exists()
    assert (tmp_path / "notes.txt.tmp").exists() and (tmp_path / runs.CHECKPOINT).exists()


def test_ctrl_c_stops_at_the_end_of_the_cycle_and_twice_at_once(tmp_path):
    """The first Ctrl+C is only recorded (raised inside a weakref callback, Python would drop
    it: a run went on in CI); the loop stops at the end of the cycle, a second press at once."""
    from her_lab.config import her_preset
    from her_lab.train_her import train_her

    runs._on_ctrl_c(signal.SIGINT, None)  # the handler, as the first signal calls it: recorded
    with pytest.raises(KeyboardInterrupt):
        runs._on_ctrl_c(signal.SIGINT, None)  # the second: at once (the first is still pending)
    cfg = her_preset("FetchReach-v4").replace(epochs=1, cycles=3, episodes_per_cycle=1, workers=1, n_batches=2,
                                               batch_size=32, test_episodes=1)
    with pytest.raises(runs.TrainingInterrupted, match="no epoch had finished"):  # (nothing to --resume from)
        train_her("FetchReach-v4", cfg, seed=0, run_dir=tmp_path, progress=False)
    assert runs.load_checkpoint(tmp_path / runs.INTERRUPTED)["progress"]["interrupted_in_cycle"] == 1
    runs.raise_pending_ctrl_c()  # it was consumed: nothing is pending any more
