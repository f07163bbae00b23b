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


@pytest.mark.parametrize("sweep_dir", sorted(p.parent for p in (ASSETS / "ablations").glob("*/summary.json"))
                         + sorted(p.parent for p in (ASSETS / "recipes").glob("*/summary.json")),
                         ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_result_in_a_sweep_summary_has_its_run(sweep_dir):
    """Each seed's final success in summary.json is the final_eval.json of a run directory that
    carries the command that trained it (with that seed), its log, metrics and curve; and every
    goal-height split beside the summary scores the same episodes the same (a stale or
    hand-edited number fails here)."""
    import json

    summary = json.loads((sweep_dir / "summary.json").read_text())
    finals = {}
    for variant, v in summary["variants"].items():
        for seed, success in zip(v["seeds"], v["final_success"], strict=True):
            run = sweep_dir / f"{variant}-seed{seed}"
            for name in ("config.json", "metrics.csv", "train.log", "learning_curve.png", "final_eval.json"):
                assert (run / name).exists(), f"{run.name} has no {name}"
            command = json.loads((run / "config.json").read_text())["command"]
            assert command.startswith(f"her-lab train {summary['env_id']} ") and f" --seed {seed} " in command, command
            final = json.loads((run / "final_eval.json").read_text())
            assert (final["episodes"], final["seed"]) == (summary["eval_episodes"], summary["eval_seed"]), run.name
            assert round(final["success_rate"], 2) == round(success, 2), run.name
            finals[run.name] = final["success_rate"]
    split = sweep_dir / "final_agents_by_goal_height.json"
    if split.exists():
        for name, r in json.loads(split.read_text())["runs"].items():
            if name in finals:
                assert r["success_rate"] == finals[name], name
                assert r["success_air"] * r["air_goals"] + r["success_table"] * (r["episodes"] - r["air_goals"]) \
                    == pytest.approx(r["success_rate"] * r["episodes"]), name


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_evaluations_are_on_file_and_quoted(path):
    """assets/README.md's table quotes NAME/eval-seed{0,1}.json, the output of the eval command it shows."""
    import json

    table_row = next(line for line in (ASSETS / "README.md").read_text().splitlines()
                     if line.startswith(f"| `checkpoints/{path.name}`"))
    for seed in (0, 1):
        result = json.loads((CHECKPOINTS / path.stem / f"eval-seed{seed}.json").read_text())
        assert result["env_id"] == load_checkpoint(path)["env_id"] and result["episodes"] == 100
        quoted = (f"{result['success_rate']:.2f}" if "success_rate" in result
                  else f"{result['mean_return']:.1f} ± {result['std_return']:.1f}")
        assert quoted in table_row, f"assets/README.md does not quote {path.stem}/eval-seed{seed}.json ({quoted})"


def test_reach_evaluation_on_file_is_what_the_command_gives():
    import json

    result = evaluate_checkpoint(CHECKPOINTS / "FetchReach-v4.pt", episodes=100, seed=0, workers=1)
    on_file = json.loads((CHECKPOINTS / "FetchReach-v4" / "eval-seed0.json").read_text())
    assert result["success_rate"] == on_file["success_rate"]
    assert result["mean_return"] == pytest.approx(on_file["mean_return"], abs=0.05)
