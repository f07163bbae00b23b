"""The shipped agents load, carry their provenance, and still do their job (a few episodes;
the full 100-episode evaluations are in benchmarks/RESULTS.md)."""

from pathlib import Path

import pytest

from her_lab.evaluate import evaluate_checkpoint
from her_lab.runs import load_checkpoint

ASSETS = Path(__file__).resolve().parents[1] / "assets"
CHECKPOINTS = ASSETS / "checkpoints"
SHIPPED = sorted(CHECKPOINTS.glob("*.pt"))


def test_pendulum_agent_is_shipped():
    assert (CHECKPOINTS / "pendulum-ddpg.pt").exists()


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_checkpoint_has_provenance(path):
    ckpt = load_checkpoint(path)
    assert ckpt["command"].startswith(f"her-lab train {ckpt['env_id']}")
    stem = path.stem
    for name in ("metrics.csv", "learning_curve.png", "config.json"):
        assert (CHECKPOINTS / stem / name).exists(), f"{stem}/{name} missing"
    assert ckpt["metrics"], "the training metrics travel with the checkpoint"


def test_pendulum_checkpoint_reaches_minus_200():
    result = evaluate_checkpoint(CHECKPOINTS / "pendulum-ddpg.pt", episodes=10, seed=0)
    assert result["mean_return"] >= -200
    # an already loaded checkpoint is evaluated the same way (benchmarks/ablation.py loads once)
    loaded = load_checkpoint(CHECKPOINTS / "pendulum-ddpg.pt")
    assert evaluate_checkpoint(loaded, episodes=10, seed=0) == result


@pytest.mark.parametrize("env_id,minimum", [("FetchReach-v4", 0.9), ("FetchPush-v4", 0.7),
                                            ("FetchPickAndPlace-v4", 0.6)])
def test_fetch_checkpoint_succeeds(env_id, minimum):
    path = CHECKPOINTS / f"{env_id}.pt"
    if not path.exists():
        pytest.skip(f"{path.name} is not shipped yet (see assets/README.md)")
    result = evaluate_checkpoint(path, episodes=10, seed=123)
    assert result["env_id"] == env_id
    assert result["success_rate"] >= minimum
