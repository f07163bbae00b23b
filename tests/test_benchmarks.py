"""Each benchmark script runs end to end with a tiny budget (no timing is asserted)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def run(module: str, *args: str) -> subprocess.CompletedProcess:
    """``python -m module args...`` from the repository root, as the docs run each script. The
    timeout only catches a hang: on 2 cores shared with training runs a smoke run took over 10 min."""
    return subprocess.run([sys.executable, "-m", module, *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=1800)


@pytest.mark.slow
def test_throughput_smoke(tmp_path):
    out = tmp_path / "t.json"
    proc = run("benchmarks.throughput", "--repeats", "1", "--env-steps", "40", "--updates", "2", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert data["physics_floor_steps_per_s_per_core"] > 0
    assert set(data["env_steps_per_s"]) == {"1x1", "2x1", "2x2", "2x8"}
    assert all(ratio > 0 for ratio in data["env_ratio_to_floor"].values())
    assert set(data["independent_processes_env_steps_per_s"]) == {"2x1", "2x2", "2x8"}
    assert all(ratio > 0 for ratio in data["independent_processes_ratio_to_floor"].values())
    assert set(data["updates"]) == {"baselines", "fast", "fast-bf16", "fast-pickandplace"}
    assert all(v["updates_per_s"]["median"] > 0 for v in data["updates"].values())
    assert all(v["float32_matmuls_alone_ms"]["median"] > 0 for v in data["updates"].values())
    assert all(v["batch_8_update_ms"]["median"] > 0 for v in data["updates"].values())


@pytest.mark.slow
def test_epoch_floor_smoke(tmp_path):
    """The split covers the timed epoch, and the floor and the minutes follow from it."""
    out = tmp_path / "f.json"
    proc = run("benchmarks.epoch_floor", "--env-id", "FetchReach-v4", "--epochs", "2", "--physics-steps", "100",
               "--repeats", "1", "--variants", "batch-1024", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    split = data["epoch_seconds"]  # (one timed epoch: its medians are its own numbers)
    assert split["total"] == pytest.approx(sum(v for k, v in split.items() if k != "total"))
    assert data["epoch_totals"] == [split["total"]]
    assert min(split[k] for k in ("collection", "learning", "evaluation")) > 0
    floor = data["floor_seconds"]
    assert floor["updates"] == 10 * 40 and floor["train_env_steps"] == 10 * 2 * 50  # the Reach preset's epoch
    assert floor["epoch"] == pytest.approx(floor["physics"] + floor["update_matmuls"] + floor["update_fixed"])
    assert data["steps_to_0.9"]["median"] == np.median(data["steps_to_0.9"]["per_seed"])
    minutes = data["minutes_to_0.9"]
    assert minutes["at_this_epoch"] == pytest.approx(data["steps_to_0.9"]["median"] / 1000 * split["total"] / 60)
    assert data["provenance"]["machine"]["cores"] >= 1
    variant = data["variants"]["batch-1024"]  # timed the same way, against the preset
    assert variant["changes"] == {"batch_size": "1024"} and variant["train_env_steps"] == floor["train_env_steps"]
    assert variant["epoch_over_preset"] == pytest.approx(variant["epoch_seconds"]["total"] / split["total"])


def test_epoch_floor_refuses_an_unknown_variant_before_training():
    proc = run("benchmarks.epoch_floor", "--variants", "batch-1023")
    assert proc.returncode == 2 and "unknown variants ['batch-1023']; choose from" in proc.stderr


def test_epoch_floor_counts_each_call_in_the_epoch_it_started():
    from benchmarks.epoch_floor import PARTS, Stopwatch

    watch = Stopwatch()
    watch.calls["evaluation"] = [(0.0, 1.0), (9.0, 1.0)]  # epoch 1's tests end at 1 s, epoch 2's at 10 s
    watch.calls["collection"] = [(0.5, 0.2), (2.0, 3.0)]  # the first inside epoch 1's window: not counted
    watch.calls["learning"] = [(5.0, 2.5)]
    split = watch.epoch_split(2)
    assert split["total"] == 9.0 and split["collection"] == 3.0 and split["learning"] == 2.5
    assert split["evaluation"] == 1.0 and split["rest"] == pytest.approx(2.5)
    assert set(split) == {*PARTS, "rest", "total"}


@pytest.mark.slow
def test_where_time_goes_smoke(tmp_path):
    out = tmp_path / "w.json"
    proc = run("benchmarks.where_time_goes", "--repeats", "1", "--vector-steps", "50", "--envs-per-worker", "1",
               "--updates", "2", "--compile", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    split = data["pool_ms_per_vector_step"]["2x1"]
    assert set(split) == {"polling", "blocking"}
    assert all(v["step_ms"]["median"] >= v["own_block_ms"]["median"] > 0 for v in split.values())
    assert 0 < data["update_profile"]["fast"]["matmul_share"] < 1
    assert set(data["adam_step_us"]) == {"fused", "foreach", "single_tensor"}
    assert data["torch_compile"]["compiled_ms"]["median"] > 0


def test_the_matmul_shapes_add_up_to_the_flop_count():
    from benchmarks import throughput

    args = (28, 4, (256, 256, 256), 512)
    shapes = throughput.update_matmul_shapes(*args)
    assert sum(2.0 * m * k * n * count for m, k, n, count in shapes) == throughput.mlp_update_flops(*args)


@pytest.mark.slow
def test_pendulum_benchmark_smoke(tmp_path):
    out = tmp_path / "p.json"
    proc = run("benchmarks.pendulum_ddpg", "--presets", "fast", "--seeds", "0", "--steps", "300", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert data["runs"][0]["preset"] == "fast" and data["runs"][0]["total_steps"] == 300


@pytest.mark.slow
def test_ablation_and_summary_smoke(tmp_path):
    proc = run("benchmarks.ablation", "FetchReach-v4", "--variants", "future", "none", "--seeds", "0",
               "--epochs", "1", "--out", str(tmp_path), "--eval-episodes", "4", "--", "--cycles", "1")
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "FetchReach-v4.png").stat().st_size > 0
    summary = json.loads((tmp_path / "FetchReach-v4.json").read_text())
    assert summary["budget_epochs"] == 1 and set(summary["variants"]) == {"future", "none"}
    none = summary["variants"]["none"]
    assert none["epochs_done"] == [1]
    assert none["last5_test_success"] == [none["final_test_success"][0]]  # one epoch: its own mean
    cached = json.loads((tmp_path / "FetchReach-v4" / "none-seed0" / "final_eval.json").read_text())
    assert cached["episodes"] == 4 and none["final_eval_success"] == [cached["success_rate"]]
    assert cached["success_rate"] in (0.0, 0.25, 0.5, 0.75, 1.0)
    idle = json.loads((tmp_path / "FetchReach-v4" / "do_nothing.json").read_text())
    assert idle["episodes"] == 4 and summary["do_nothing_success"] == idle["success_rate"]
    assert f"| `none` | 0 | {none['env_steps'][0]:,.0f} |" in proc.stdout  # the table RESULTS.md shows
    # --plot-only trains nothing and summarises what exists
    proc = run("benchmarks.ablation", "FetchReach-v4", "--variants", "future", "none", "final", "--seeds", "0",
               "--epochs", "1", "--out", str(tmp_path), "--plot-only", "--eval-episodes", "4")
    assert proc.returncode == 0, proc.stderr
    assert set(json.loads((tmp_path / "FetchReach-v4.json").read_text())["variants"]) == {"future", "none"}
    proc = run("benchmarks.ablation", "FetchPush-v4", "--seeds", "0", "--out", str(tmp_path), "--plot-only")
    assert proc.returncode == 1 and "no runs of FetchPush-v4" in proc.stderr
    proc = run("benchmarks.tools.summarize_run", str(tmp_path / "FetchReach-v4" / "future-seed0"))
    assert proc.returncode == 0 and "| epoch |" in proc.stdout


@pytest.mark.slow
def test_sb3_comparison_smoke(tmp_path):
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "sb3.json"
    proc = run("benchmarks.vs_sb3", "throughput", "--repeats", "1", "--cycles", "1", "--warmup", "1",
               "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert data["config"]["updates_per_env_step"] == pytest.approx(0.2)
    for key in ("env_steps_per_s", "updates_per_s"):
        assert data[key]["her_lab"]["median"] > 0 and data[key]["sb3"]["median"] > 0
    proc = run("benchmarks.vs_sb3", "pendulum", "--seeds", "0", "--max-steps", "1000", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert {r["impl"] for r in json.loads(out.read_text())["runs"]} == {"her_lab", "sb3"}


def test_sb3_goal_policy_sees_the_achieved_goal_the_env_gives():
    """The SB3 peer's test episodes rebuild the achieved goal from the observation: on the test
    episodes themselves it must be the object position the env reports, and the observation and
    goal must pass unchanged, or the peer would be scored on other inputs than it trained on."""
    from benchmarks.vs_sb3 import PNP, sb3_goal_policy
    from her_lab.evaluate import policy_test_episodes

    seen = []
    moves = np.random.default_rng(0).uniform(-1, 1, (200, 4)).astype(np.float32)

    class Recorder:  # an SB3 model's predict, moving the arm at random
        def predict(self, obs, deterministic):
            seen.append({k: v.copy() for k, v in obs.items()})
            return moves[len(seen) - 1][None].repeat(len(obs["observation"]), 0), None

    eps = policy_test_episodes(PNP, sb3_goal_policy(Recorder()), episodes=2, seed=0, n_envs=1)
    T = eps["g"].shape[1]
    assert len(seen) == 2 * T
    for i in range(2):
        for t in range(T):
            step = seen[i * T + t]
            np.testing.assert_array_equal(step["observation"][0], eps["obs"][i, t])
            np.testing.assert_array_equal(step["achieved_goal"][0], eps["ag"][i, t])
            np.testing.assert_array_equal(step["desired_goal"][0], eps["g"][i, t])
    assert np.abs(eps["ag"][0, 0] - eps["ag"][1, 0]).max() > 0.01  # two block positions, not one, were checked


@pytest.mark.slow
def test_sb3_pickandplace_smoke(tmp_path):
    pytest.importorskip("sb3_contrib")
    out = tmp_path / "pnp.json"
    proc = run("benchmarks.vs_sb3", "pickandplace", "--seeds", "0", "--max-steps", "150", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    runs = result["runs"]
    assert [r["algo"] for r in runs] == ["tqc", "ddpg"]
    assert set(result["versions"]) == {"stable-baselines3", "sb3-contrib"}
    tqc, ddpg = (r["settings"] for r in runs)
    assert (tqc["algo"], tqc["n_critics"], ddpg["algo"], ddpg["n_critics"]) == ("TQC", 2, "DDPG", 1)
    for settings in (tqc, ddpg):  # rl-zoo's FetchPickAndPlace settings, read back from the models
        assert (settings["batch_size"], settings["net_arch"], settings["gamma"], settings["tau"]) == \
            (2048, [512, 512, 512], 0.95, 0.05)
        assert (settings["learning_starts"], settings["gradient_steps"], settings["n_sampled_goal"]) == (100, 1, 4)
    for r in runs:  # 50 updates after 100 random steps; the final agents on the sweep's 100 test goals
        assert r["env_steps"] == 150 and r["env_steps_per_s_learning"] > 0 and r["test_episodes"] == 100
        assert {"air_goals", "success_air", "success_table"} <= set(r["final_scores"])  # goal_scores' split
    # the cap: a run of 100k steps stopped after about a second, far short of its budget
    proc = run("benchmarks.vs_sb3", "pickandplace", "--algos", "ddpg", "--max-steps", "100000", "--minutes", "0.02",
               "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    (capped,) = json.loads(out.read_text())["runs"]
    assert capped["env_steps"] < 100_000 and capped["wall_seconds"] >= 1.2


@pytest.mark.slow
@pytest.mark.parametrize("module", ["env_pool", "envs"])
def test_env_pool_ab_smoke(tmp_path, module):
    out = tmp_path / "ab.json"
    if subprocess.run(["git", "cat-file", "-e", "dd86348"], cwd=ROOT, capture_output=True).returncode:
        pytest.skip("this clone lacks the commit the A/B compares against (a shallow clone?)")
    proc = run("benchmarks.env_pool_ab", "--before", "dd86348", "--module", module, "--repeats", "1",
               "--env-steps", "100", "--workers", "1", "2", "--envs-per-worker", "1", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert data["module"] == module
    assert {"1x1", "2x1"} <= set(data["env_steps_per_s"])
    assert all(layout["now_over_before"]["median"] > 0 for layout in data["env_steps_per_s"].values())


@pytest.mark.slow
def test_fetch_lookups_ab_smoke(tmp_path):
    out = tmp_path / "lookups.json"
    proc = run("benchmarks.fetch_lookups_ab", "--repeats", "1", "--env-steps", "100", "--envs-per-worker", "1",
               "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    layout = json.loads(out.read_text())["1x1"]
    assert layout["with"]["median"] > 0 and layout["without"]["median"] > 0
    assert layout["with_over_without"]["median"] > 0


@pytest.mark.slow
def test_compare_runs_smoke(tmp_path):
    shipped = ROOT / "assets" / "checkpoints" / "FetchReach-v4"
    ckpt = ROOT / "assets" / "checkpoints" / "FetchReach-v4.pt"
    out = tmp_path / "same.json"
    proc = run("benchmarks.tools.compare_runs", str(shipped), str(shipped), "--checkpoints", str(ckpt), str(ckpt),
               "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert data["bit_identical"] and data["checkpoints"]["identical"] and data["checkpoints"]["tensors"] > 0
    # the same run written by today's code: float64 test success (0.35, not 0.3499999940395355) still matches
    lines = (shipped / "metrics.csv").read_text().splitlines()
    header, rows = lines[0].split(","), [line.split(",") for line in lines[1:]]
    today = tmp_path / "today"
    today.mkdir()
    col = header.index("test_success")
    for row in rows:
        row[col] = repr(float(f"{float(row[col]):.6g}"))
    (today / "metrics.csv").write_text("\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n")
    assert run("benchmarks.tools.compare_runs", str(shipped), str(today)).returncode == 0
    # a run that differs in one loss, from epoch 2 on, is not
    rows[1][header.index("critic_loss")] = "0.5"
    (today / "metrics.csv").write_text("\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n")
    proc = run("benchmarks.tools.compare_runs", str(shipped), str(today), "--out", str(out))
    assert proc.returncode == 1
    assert json.loads(out.read_text())["metrics"]["first_difference"]["epoch"] == 2


@pytest.mark.slow
def test_train_layouts_smoke(tmp_path):
    out = tmp_path / "layouts.json"
    proc = run("benchmarks.train_layouts", "FetchReach-v4", "--layouts", "1x1", "2x1", "--repeats", "1",
               "--out", str(out), "--epochs", "1", "--cycles", "1", "--set", "n_batches=2")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert set(data["layouts"]) == {"1x1", "2x1"}
    for layout in data["layouts"].values():
        (row,) = layout["runs"]
        assert row["wall_s"] > row["train_s"] > 0 and 0.0 <= row["test_success"] <= 1.0
        assert row["seed"] == 0 and row["epoch_wall_s"] == [row["train_s"]]
        assert layout["spread"]["train_s"] == {"median": row["train_s"], "min": row["train_s"],
                                               "max": row["train_s"], "n": 1}
    assert data["extra_args"] == ["--epochs", "1", "--cycles", "1", "--set", "n_batches=2"]


def test_train_layouts_rejects_a_malformed_layout():
    proc = run("benchmarks.train_layouts", "FetchReach-v4", "--layouts", "2by2")
    assert proc.returncode == 2 and "WORKERSxTHREADS" in proc.stderr


def test_final_actions_update_adds_agents_and_keeps_the_earlier_ones(tmp_path):
    import shutil

    ckpt = ROOT / "assets" / "checkpoints" / "FetchReach-v4.pt"
    later = tmp_path / "later.pt"
    shutil.copyfile(ckpt, later)
    out = tmp_path / "actions.json"
    assert run("benchmarks.final_actions", str(ckpt), "--episodes", "2", "--out", str(out)).returncode == 0
    proc = run("benchmarks.final_actions", str(later), "--episodes", "2", "--out", str(out), "--update")
    assert proc.returncode == 0, proc.stderr
    runs = json.loads(out.read_text())["runs"]
    assert set(runs) == {"FetchReach-v4", "later"} and runs["FetchReach-v4"] == runs["later"]
    # other episodes than the file's: refused, the file kept
    proc = run("benchmarks.final_actions", str(later), "--episodes", "3", "--out", str(out), "--update")
    assert proc.returncode == 2 and "--episodes 2" in proc.stderr
    assert set(json.loads(out.read_text())["runs"]) == {"FetchReach-v4", "later"}


def test_final_actions_splits_pick_and_place_success_by_goal_height(tmp_path):
    ckpt = ROOT / "assets" / "checkpoints" / "FetchPickAndPlace-v4.pt"
    out = tmp_path / "actions.json"
    proc = run("benchmarks.final_actions", str(ckpt), "--episodes", "6", "--seed", "0", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    # (a smoke test of the command: the split's arithmetic is tested in test_diagnostics)
    r = json.loads(out.read_text())["runs"]["FetchPickAndPlace-v4"]
    assert r["air_goals"] == 5  # of eval seed 0's first six goals, five are in the air
    assert r["success_air"] is not None and r["success_table"] is not None
    assert "on the 5 goals in the air" in proc.stdout and "on the 1 others" in proc.stdout


def test_stable_from_is_the_first_epoch_after_the_last_dip():
    from benchmarks.epoch_evals import stable_from

    assert stable_from([0.3, 1.0, 0.9, 1.0, 1.0], 1.0) == 4
    assert stable_from([1.0, 1.0], 1.0) == 1
    assert stable_from([1.0, 0.99], 1.0) is None
    assert stable_from([0.95, 0.89, 0.91], 0.9) == 3


@pytest.mark.slow
def test_epoch_evals_smoke(tmp_path):
    out = tmp_path / "evals.json"
    proc = run("benchmarks.epoch_evals", "FetchReach-v4", "--seeds", "0", "--epochs", "2", "--episodes", "2",
               "--out", str(out), "--cycles", "1", "--set", "n_batches=2")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    rates = data["seeds"]["0"]["success_per_epoch"]
    assert len(rates) == 2 and all(r in (0.0, 0.5, 1.0) for r in rates)
    assert data["extra_args"] == ["--cycles", "1", "--set", "n_batches=2"]


def test_take_off_per_variant_draws_each_variant_over_the_epochs_all_its_seeds_logged(tmp_path):
    """Two seeds of one variant (one of them a run resumed onto the air column) and one of another:
    the mean, lowest and highest over seeds at each epoch both seeds have; the figure is written."""
    from benchmarks.tools.take_off import variant_curves
    from her_lab import runs
    metrics = {}
    for name, success, air in (("final-seed0", [0.1, 0.3, 0.5], [np.nan, 0.02, 0.04]),
                               ("final-seed1", [0.3, 0.5], [0.00, 0.02]), ("report-seed0", [0.0, 0.1, 0.0], None)):
        rows = [{"epoch": e + 1, "env_steps": 8 * (e + 1), "test_success": s, "achieved_moved": 0.5,
                 "reached_share": 0.7, "mean_q": -1.0, "q_std": 1.0} | ({} if air is None else
                                                                        {"air_reached_share": air[e]})
                for e, s in enumerate(success)]
        (tmp_path / name).mkdir()
        runs.write_metrics(rows, tmp_path / name / runs.METRICS)
        metrics[tmp_path / name] = runs.read_metrics(tmp_path / name / runs.METRICS)
    steps, mean, low, high = variant_curves(metrics, "test_success")["final"]
    assert steps.tolist() == [8, 16] and mean.tolist() == pytest.approx([0.2, 0.4])
    assert low.tolist() == [0.1, 0.3] and high.tolist() == [0.3, 0.5]
    air = variant_curves(metrics, "air_reached_share")
    assert set(air) == {"final"}  # report-seed0 never logged it
    assert air["final"][1].tolist() == pytest.approx([0.0, 0.02])  # seed 0's NaN epoch: seed 1's value alone
    assert variant_curves(metrics, "test_success")["report"][1].tolist() == [0.0, 0.1, 0.0]
    out = tmp_path / "take_off.png"
    proc = run("benchmarks.tools.take_off", *map(str, metrics), "--out", str(out), "--window", "2", "--per-variant")
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 0 and set(json.loads(out.with_suffix(".json").read_text())) == set(
        p.name for p in metrics)


def test_final_actions_on_the_test_goals_replays_the_final_evaluation(tmp_path):
    """--test-goals scores the episodes experiment.evaluate_final scored (one env, eval seed 0), splits
    them by goal height, says when a run's final_eval.json disagrees, and keeps the two kinds of
    file apart."""
    import shutil

    from her_lab.experiment import evaluate_final, plan
    job = plan("FetchPickAndPlace-v4", ["default"], [1], tmp_path, epochs=70, eval_episodes=4)[0]
    run_dir = job.run_dir
    run_dir.mkdir()
    shutil.copyfile(ROOT / "assets" / "checkpoints" / "FetchPickAndPlace-v4.pt", run_dir / "checkpoint.pt")
    final_eval = evaluate_final(job)  # what a sweep caches for this run
    out = tmp_path / "by_height.json"
    proc = run("benchmarks.final_actions", str(run_dir / "checkpoint.pt"), "--test-goals", "--episodes", "4",
               "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    r = data["runs"][run_dir.name]
    assert (data["seed"], data["episodes"]) == (0, 4) and "as in final_eval.json" in proc.stdout
    assert {k: r[k] for k in ("success_rate", "air_goals", "success_air", "success_table")} == {
        k: final_eval[k] for k in ("success_rate", "air_goals", "success_air", "success_table")}
    assert r["air_goals"] == 3  # of eval seed 0's first four goals in one env, three are in the air
    (run_dir / "final_eval.json").write_text(json.dumps({"episodes": 4, "seed": 0, "success_rate": 0.123}))
    proc = run("benchmarks.final_actions", str(run_dir / "checkpoint.pt"), "--test-goals", "--episodes", "4",
               "--out", str(out))
    assert proc.returncode == 0 and "NOT final_eval.json's 0.12" in proc.stdout
    assert json.loads(out.read_text())["runs"][run_dir.name]["final_eval"] == 0.123
    proc = run("benchmarks.final_actions", str(ROOT / "assets" / "checkpoints" / "pendulum-ddpg.pt"), "--test-goals",
               "--out", str(tmp_path / "ddpg.json"))
    assert proc.returncode == 2 and "scores goal agents" in proc.stderr and not (tmp_path / "ddpg.json").exists()
    # a recorded-episodes run cannot be added to a test-goals file, nor the other way round
    proc = run("benchmarks.final_actions", str(run_dir / "checkpoint.pt"), "--episodes", "4", "--seed", "0",
               "--out", str(out), "--update")
    assert proc.returncode == 2 and "give --test-goals" in proc.stderr
    proc = run("benchmarks.final_actions", str(run_dir / "checkpoint.pt"), "--test-goals", "--seed", "3",
               "--out", str(out))
    assert proc.returncode == 2 and "leave --seed out" in proc.stderr
    # the zero action on the same episodes: it cannot reach a goal in the air (the block rests on the table)
    proc = run("benchmarks.final_actions", "do-nothing:FetchPickAndPlace-v4", "--test-goals", "--episodes", "4",
               "--out", str(out), "--update")
    assert proc.returncode == 0, proc.stderr
    idle = json.loads(out.read_text())["runs"]["do-nothing"]
    assert idle["air_goals"] == r["air_goals"] and idle["success_air"] == 0.0 and "final_eval" not in idle
    proc = run("benchmarks.final_actions", "do-nothing:FetchPickAndPlace-v4", "--out", str(tmp_path / "x.json"))
    assert proc.returncode == 2 and "only with --test-goals" in proc.stderr


def test_target_range_measures_the_unclipped_targets_of_a_run(tmp_path):
    """On a tiny Reach run without clipping; then with a target critic that says Q' = 10 everywhere,
    every target is r + 0.98 * 10 > 0: all of them above the range, none below."""
    import torch

    from her_lab import runs
    from her_lab.config import her_preset
    from her_lab.train_her import train_her

    cfg = her_preset("FetchReach-v4").replace(epochs=1, cycles=2, n_batches=2, batch_size=32, hidden_sizes=(16,),
                                              test_episodes=2, clip_return=False, workers=1)
    run_dir = tmp_path / "reach-seed0"
    train_her("FetchReach-v4", cfg, seed=0, run_dir=run_dir, progress=False)
    out = tmp_path / "range.json"
    proc = run("benchmarks.target_range", str(run_dir), "--batches", "3", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    row = json.loads(out.read_text())["runs"]["reach-seed0"]
    assert row["samples"] == 3 * 32 and row["clip_return"] is False and row["range"] == "[-50, 0]"
    assert row["min"] <= row["q001"] <= row["median"] <= row["q999"] <= row["max"]
    assert (row["share_above_0"] > 0) == (row["max"] > 0)

    ckpt = runs.load_checkpoint(run_dir / runs.CHECKPOINT)
    critic = ckpt["agent"]["ddpg"]["critic_target"]
    last_weight = [k for k in critic if k.endswith("weight")][-1]
    critic[last_weight] = torch.zeros_like(critic[last_weight])
    critic[last_weight.replace("weight", "bias")] = torch.full_like(critic[last_weight.replace("weight", "bias")], 10.0)
    runs.atomic_torch_save(ckpt, run_dir / runs.CHECKPOINT)
    proc = run("benchmarks.target_range", str(run_dir), "--batches", "3", "--out", str(out), "--update")
    assert proc.returncode == 0, proc.stderr
    row = json.loads(out.read_text())["runs"]["reach-seed0"]
    assert row["share_above_0"] == 1.0 and row["share_below_lowest"] == 0.0
    assert row["min"] == pytest.approx(-1 + 0.98 * 10, abs=1e-4) and row["max"] == pytest.approx(0.98 * 10, abs=1e-4)
