"""The command line: error cases (exit 2, nothing written) and short end-to-end runs."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from her_lab.cli import main

REPO = Path(__file__).resolve().parents[1]


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "her_lab.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=600)


@pytest.mark.parametrize("args,message", [
    (["train", "CartPole-v1"], "unknown env id 'CartPole-v1'. Supported: Pendulum-v1"),
    (["train", "Pendulum-v1", "--preset", "turbo"], "unknown DDPG preset 'turbo'"),
    (["train", "FetchPush-v4", "--preset", "turbo"], "unknown HER preset 'turbo'"),
    (["train", "Pendulum-v1", "--strategy", "future"], "are HER options"),
    (["train", "FetchReach-v4", "--steps", "100"], "are DDPG options"),
    (["eval", "no/such/checkpoint.pt"], "does not exist"),
    (["train", "FetchReach-v4", "--set", "polyk=0.8"], "expected FIELD=VALUE with FIELD one of"),
    (["train", "FetchReach-v4", "--set", "k=four"], "'four' is not a valid int"),
    (["train", "FetchReach-v4", "--set", "strategy=best"], "unknown goal strategy 'best'"),
    (["view", "no/such/checkpoint.pt"], "does not exist"),
    (["record", "zero", "--out", "x.npz"], "--env is needed"),
])
def test_bad_input_exit_code_and_message(args, message, tmp_path, capsys):
    run_dir = tmp_path / "run"
    code = main([*args, "--run-dir", str(run_dir)] if args[0] == "train" else args)
    assert not (Path.cwd() / "x.npz").exists()
    assert code == 2
    assert message in capsys.readouterr().err
    assert not run_dir.exists(), "nothing may be written for bad input"


def test_non_positive_steps_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["train", "Pendulum-v1", "--steps", "0"])
    assert exc.value.code == 2
    assert "must be a positive integer" in capsys.readouterr().err


def test_corrupt_and_mismatched_checkpoints(tmp_path, capsys):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint at all")
    assert main(["eval", str(bad)]) == 2
    assert "corrupt or truncated" in capsys.readouterr().err
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    assert main(["eval", str(foreign)]) == 2
    assert "not a her_lab checkpoint" in capsys.readouterr().err


def test_refuses_non_empty_run_dir(tmp_path, capsys):
    (tmp_path / "keep.txt").write_text("precious")
    assert main(["train", "Pendulum-v1", "--steps", "10", "--run-dir", str(tmp_path)]) == 2
    assert "not empty" in capsys.readouterr().err
    assert (tmp_path / "keep.txt").read_text() == "precious"


def test_pendulum_end_to_end(tmp_path):
    run_dir = tmp_path / "pend"
    out = run_cli("train", "Pendulum-v1", "--steps", "400", "--seed", "1", "--run-dir", str(run_dir), "--no-progress")
    assert out.returncode == 0, out.stderr
    for name in ("config.json", "metrics.csv", "checkpoint.pt", "learning_curve.png"):
        assert (run_dir / name).stat().st_size > 0
    header = (run_dir / "metrics.csv").read_text().splitlines()[0].split(",")
    for column in ("env_steps", "episode_return", "eval_return", "critic_loss", "actor_loss", "mean_q"):
        assert column in header
    config = json.loads((run_dir / "config.json").read_text())
    assert config["command"].startswith("her-lab train Pendulum-v1")
    ev = run_cli("eval", str(run_dir / "checkpoint.pt"), "--episodes", "2", "--json")
    result = json.loads(ev.stdout)
    assert result["env_id"] == "Pendulum-v1" and result["episodes"] == 2
    assert -2000 < result["mean_return"] <= 0 and result["std_return"] >= 0
    # a Pendulum checkpoint is refused where a Fetch agent is expected
    from her_lab.runs import CheckpointError, load_checkpoint

    with pytest.raises(CheckpointError, match="trained on Pendulum-v1"):
        load_checkpoint(run_dir / "checkpoint.pt", env_id="FetchReach-v4")


def test_same_seed_same_training(tmp_path):
    from her_lab.config import ddpg_preset
    from her_lab.train_ddpg import train_ddpg

    cfg = ddpg_preset("fast").replace(total_steps=300, learning_starts=100, eval_every=300, eval_episodes=1)
    a = train_ddpg("Pendulum-v1", cfg, seed=3, progress=False)
    b = train_ddpg("Pendulum-v1", cfg, seed=3, progress=False)
    keys = [k for k in a.metrics[0] if k != "wall_time"]
    rows_a = np.array([[m[k] for k in keys] for m in a.metrics], dtype=float)
    rows_b = np.array([[m[k] for k in keys] for m in b.metrics], dtype=float)
    assert rows_a.shape == rows_b.shape and len(rows_a) >= 2
    assert np.array_equal(rows_a, rows_b, equal_nan=True)
    assert a.final_eval == b.final_eval


def test_set_overrides_config_fields():
    from her_lab.cli import _apply_overrides
    from her_lab.config import her_preset

    cfg = _apply_overrides(her_preset("FetchPush-v4"), ["polyak=0.8", "normalize=false", "hidden_sizes=64,64"])
    assert cfg.polyak == 0.8 and cfg.normalize is False and cfg.hidden_sizes == (64, 64)
