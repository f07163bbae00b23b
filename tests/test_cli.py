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
    (["record", "random", "--env", "Pendulum-v1", "--out", "x.npz"], "Pendulum-v1 is not a goal env"),
    (["view", "x.npz"], "does not exist; make one with `her-lab record`"),
    (["train", "Pendulum-v1", "--set", "tau=5"], "tau must be in (0, 1], got 5.0"),
    (["train", "Pendulum-v1", "--set", "hidden_sizes=64"], "hidden_sizes must be two positive widths"),
    (["train", "FetchReach-v4", "--set", "polyak=1.5"], "polyak must be in [0, 1], got 1.5"),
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


def test_view_buffer_errors_come_before_any_recording(tmp_path, capsys):
    """view --buffer: a shipped checkpoint has no replay buffer beside it, the exports show no
    buffer, and a junk resume state or one without its run's checkpoint is refused."""
    shipped = str(REPO / "assets" / "checkpoints" / "FetchPush-v4.pt")
    assert main(["view", shipped, "--buffer"]) == 2
    assert "--buffer: no replay buffer beside" in capsys.readouterr().err
    assert main(["view", shipped, "--buffer", "--export-html", str(tmp_path / "x.html")]) == 2
    assert "shown by the live viewer only" in capsys.readouterr().err
    junk = tmp_path / "resume_state-0001.pt"
    junk.write_bytes(b"not a pickle")
    assert main(["view", str(junk)]) == 2
    assert "is not a her_lab resume state, or it is corrupt" in capsys.readouterr().err
    assert not (tmp_path / "x.html").exists()


@pytest.mark.parametrize("junk", [b"not a checkpoint at all", b"junk\n", b"hello", b"abcdefgh12345"])
def test_junk_checkpoints_are_corrupt_not_a_traceback(junk, tmp_path, capsys):
    """The unpickler fails on junk in many ways (KeyError, IndexError, ...): one message for all."""
    bad = tmp_path / "bad.pt"
    bad.write_bytes(junk)
    assert main(["eval", str(bad)]) == 2
    assert "corrupt or truncated" in capsys.readouterr().err


def test_run_dir_that_is_a_file_or_cannot_be_made(tmp_path, capsys):
    (tmp_path / "afile").write_text("mine")
    assert main(["train", "Pendulum-v1", "--steps", "10", "--run-dir", str(tmp_path / "afile")]) == 2
    assert "is a file, not a directory" in capsys.readouterr().err
    assert (tmp_path / "afile").read_text() == "mine"
    assert main(["train", "Pendulum-v1", "--steps", "10", "--run-dir", str(tmp_path / "afile" / "run")]) == 2
    assert "cannot create run directory" in capsys.readouterr().err


def test_record_makes_missing_folders_and_checks_its_input_first(tmp_path, capsys):
    out = tmp_path / "new" / "folder" / "zero.npz"
    assert main(["record", "zero", "--env", "FetchReach-v4", "--episodes", "1", "--out", str(out)]) == 0
    assert out.is_file()
    (tmp_path / "afile").write_text("mine")
    assert main(["record", "zero", "--env", "FetchReach-v4", "--out", str(tmp_path / "afile" / "x.npz")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
    shipped = Path(__file__).resolve().parents[1] / "assets" / "checkpoints" / "FetchPickAndPlace-v4.pt"
    assert main(["record", str(shipped), "--env", "FetchPush-v4", "--out", str(tmp_path / "y.npz")]) == 2
    assert "this checkpoint is a FetchPickAndPlace-v4 agent" in capsys.readouterr().err
    assert not (tmp_path / "y.npz").exists()
    assert main(["view", str(out), "--export-html", str(tmp_path / "x.html"), "--episode", "5"]) == 2
    assert "the recording has episodes 0-0" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["view", str(out), "--port", "99999"])
    assert exc.value.code == 2 and "1-65535" in capsys.readouterr().err
    for host in ("192.0.2.1", "no-such-host.invalid"):  # viser would wait forever to serve on these
        with pytest.raises(SystemExit) as exc:
            main(["view", str(out), "--host", host])
        assert exc.value.code == 2 and f"cannot serve on '{host}'" in capsys.readouterr().err


def test_mismatched_checkpoints(tmp_path, capsys):
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    assert main(["eval", str(foreign)]) == 2
    assert "not a her_lab checkpoint" in capsys.readouterr().err


def test_refuses_non_empty_run_dir(tmp_path, capsys):
    (tmp_path / "keep.txt").write_text("precious")
    assert main(["train", "Pendulum-v1", "--steps", "10", "--run-dir", str(tmp_path)]) == 2
    assert "not empty" in capsys.readouterr().err
    assert (tmp_path / "keep.txt").read_text() == "precious"


@pytest.mark.slow
def test_her_without_progress_bar_logs_each_epoch(tmp_path):
    out = run_cli("train", "FetchReach-v4", "--epochs", "2", "--workers", "1", "--cycles", "1", "--set", "n_batches=2",
                  "--set", "batch_size=32", "--set", "test_episodes=1", "--run-dir", str(tmp_path / "r"), "--no-progress")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert [line.split(":")[0] for line in lines if line.startswith("epoch ")] == ["epoch 1/2", "epoch 2/2"]
    assert lines[-1].startswith("done: epoch 2, test success ")


@pytest.mark.slow
def test_pendulum_end_to_end(tmp_path):
    run_dir = tmp_path / "pend"
    out = run_cli("train", "Pendulum-v1", "--steps", "400", "--seed", "1", "--run-dir", str(run_dir), "--no-progress")
    assert out.returncode == 0, out.stderr
    # --no-progress logs each evaluation; before learning_starts there is no loss yet ("-", not nan)
    assert "step 400/400: eval return" in out.stdout and "critic loss -" in out.stdout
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


@pytest.mark.slow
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
    from her_lab.experiment import build_config

    cfg = build_config("FetchPush-v4", assignments=["polyak=0.8", "normalize=false", "hidden_sizes=64,64"])
    assert cfg.polyak == 0.8 and cfg.normalize is False and cfg.hidden_sizes == (64, 64)


def test_strategy_and_noise_parse_to_their_enums():
    from her_lab.cli import build_parser
    from her_lab.experiment import ExperimentError, build_config
    from her_lab.her import GoalStrategy
    from her_lab.noise import NoiseKind

    assert build_config("FetchPush-v4", assignments=["strategy=final"]).strategy is GoalStrategy.FINAL
    assert build_config("Pendulum-v1", assignments=["noise=ou"]).noise is NoiseKind.OU
    with pytest.raises(ExperimentError, match="unknown noise 'pink'; choose one of"):
        build_config("Pendulum-v1", assignments=["noise=pink"])
    args = build_parser().parse_args(["train", "FetchPush-v4", "--strategy", "episode"])
    assert args.strategy is GoalStrategy.EPISODE


# ------------------------------------------------------------------------------ view A.pt B.pt
SHIPPED = REPO / "assets" / "checkpoints"


def test_view_parses_one_or_two_sources():
    from her_lab.cli import build_parser

    assert build_parser().parse_args(["view", "a.pt"]).source == ["a.pt"]
    args = build_parser().parse_args(["view", "a.pt", "runs/b/checkpoint.pt", "--episodes", "2", "--seed", "4"])
    assert (args.source, args.episodes, args.seed) == (["a.pt", "runs/b/checkpoint.pt"], 2, 4)


def test_view_two_sources_errors(tmp_path, capsys):
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint at all")
    pnp, push = str(SHIPPED / "FetchPickAndPlace-v4.pt"), str(SHIPPED / "FetchPush-v4.pt")
    cases = [
        ([pnp, push], "FetchPickAndPlace-v4.pt is a FetchPickAndPlace-v4 agent and"),
        ([pnp, push], "a FetchPush-v4 agent; compare two agents of the same env"),
        ([pnp, str(junk)], "corrupt or truncated"),
        ([pnp, "no/such/b.pt"], "does not exist"),
        ([pnp, "rec.npz"], "rec.npz is a recording; `her-lab view A.pt B.pt` compares two checkpoints"),
        ([pnp, pnp, pnp], "3 sources: give one"),
        ([pnp, pnp, "--export-html", str(tmp_path / "x.html")], "show one agent; give one source"),
        ([str(SHIPPED / "pendulum-ddpg.pt")] * 2, "the viewer replays Fetch (goal env) agents only"),
    ]
    for sources, message in cases:
        assert main(["view", *sources]) == 2, sources
        assert message in capsys.readouterr().err
    assert not (tmp_path / "x.html").exists()


def test_short_names_tell_two_checkpoints_apart():
    from her_lab.cli import _short_names

    assert _short_names([Path("a/x.pt"), Path("b/y.pt")]) == ("x.pt", "y.pt")
    assert _short_names([Path("runs/r1/checkpoint.pt"), Path("runs/r2/checkpoint.pt")]) == \
        ("r1/checkpoint.pt", "r2/checkpoint.pt")
    assert _short_names([Path("a/x.pt"), Path("a/x.pt")]) == ("x.pt", "x.pt")


def test_view_two_checkpoints_records_both_on_the_same_episodes(tmp_path, monkeypatch, capsys):
    """Two copies of one agent: the same episodes, step for step; served, then stopped."""
    import shutil

    from her_lab.viewer import ReplayViewer

    for run in ("run1", "run2"):
        (tmp_path / run).mkdir()
        shutil.copy(SHIPPED / "FetchPickAndPlace-v4.pt", tmp_path / run / "checkpoint.pt")
    served = []
    monkeypatch.setattr(ReplayViewer, "serve_forever", lambda self: (served.append(self), self.close()))
    code = main(["view", str(tmp_path / "run1" / "checkpoint.pt"), str(tmp_path / "run2" / "checkpoint.pt"),
                 "--episodes", "1", "--seed", "3", "--port", "18731", "--host", "127.0.0.1"])
    assert code == 0, capsys.readouterr().err
    (v,) = served
    assert v.labels == ("run1/checkpoint.pt", "run2/checkpoint.pt")
    a, b = v.recording, v.recording_b
    assert a.seed == b.seed == 3 and a.n_episodes == 1 and a.source.endswith("run1/checkpoint.pt")
    np.testing.assert_array_equal(a.g, b.g)
    np.testing.assert_allclose(a.q_value, b.q_value, atol=1e-5)
    assert not np.isnan(a.q_value).any()
    assert "A = run1/checkpoint.pt, B = run2/checkpoint.pt" in capsys.readouterr().out
