"""`her-lab sweep` and the experiment layer under it: variants, the (variant, seed) grid on a
local Ray and serially, resume after a kill, the summary's statistics, and bad input (exit 2,
nothing written)."""

import itertools
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from her_lab import runs
from her_lab.config import config_to_dict, her_preset
from her_lab.experiment import VARIANTS, ExperimentError, plan, with_earlier_runs
from her_lab.runs import FINAL_EVAL
from her_lab.stats import bootstrap_ci, iqm, steps_to_reach
from her_lab.sweep import SUMMARY
from tests.helpers import wait_for

ROOT = Path(__file__).resolve().parents[1]
TINY = ["--", "--set", "cycles=2", "--set", "episodes_per_cycle=2", "--set", "n_batches=5", "--set", "batch_size=64",
        "--set", "test_episodes=2"]


def sweep_cmd(out: Path, *args: str) -> list[str]:
    return [sys.executable, "-m", "her_lab.cli", "sweep", "FetchReach-v4", "--variants", "default", "none",
            "--seeds", "0", "1", "--out", str(out), "--eval-episodes", "4", "--no-progress", *args]


# --------------------------------------------------------------------------- statistics
def test_iqm_is_the_mean_of_the_middle_half():
    assert iqm([0.0, 0.2, 0.4, 0.6, 1.0]) == pytest.approx(0.4)  # 0.2, 0.4, 0.6 kept
    assert iqm([0.1, 0.9, 0.3, 0.7]) == pytest.approx(0.5)  # 0.3, 0.7 kept
    assert iqm([0.5]) == 0.5


def test_bootstrap_ci_matches_the_exact_resampling_distribution():
    values = np.array([0.1, 0.5, 0.6, 0.9])
    # every one of the 4^4 equally likely resamples, by hand
    exact = np.sort([iqm(values[list(idx)]) for idx in itertools.product(range(4), repeat=4)])
    low, high = bootstrap_ci(values, n_resamples=20_000)
    assert low == pytest.approx(np.quantile(exact, 0.025), abs=0.03)
    assert high == pytest.approx(np.quantile(exact, 0.975), abs=0.03)
    assert bootstrap_ci([0.7]) == (0.7, 0.7) and bootstrap_ci([0.3, 0.3]) == (0.3, 0.3)


def test_steps_to_reach_needs_three_epochs_at_the_level():
    rows = [{"env_steps": 1000 * (i + 1), "wall_time": 60.0 * (i + 1), "test_success": s}
            for i, s in enumerate([0.1, 0.95, 0.5, 0.9, 0.9, 0.95, 1.0])]
    assert steps_to_reach(rows, 0.9) == 6000  # a lone 0.95 at epoch 2 is not it; epochs 4-6 are
    assert steps_to_reach(rows, 0.9, key="wall_time") == 360.0
    assert steps_to_reach(rows[:3], 0.9) is None


# --------------------------------------------------------------------------- bad input

def test_steps_to_reach_counts_a_level_stored_as_float32():
    """Older runs stored test success as float32: three tests of 0.9 read 0.8999999762 each."""
    stored = float(np.float32(0.9))
    rows = [{"env_steps": 1000 * (i + 1), "test_success": s} for i, s in enumerate([0.5, stored, stored, stored])]
    assert steps_to_reach(rows, 0.9) == 4000
    below = float(np.float32(0.9 - 1 / 60))  # one test episode short in a 3-epoch mean: does not count
    assert steps_to_reach([{**r, "test_success": below} for r in rows], 0.9) is None


def test_steps_to_reach_is_exact_on_counts():
    """54 of 60 test episodes is 0.9 exactly, 53 is not, whatever the floats of the rates say."""
    def rows(counts):
        return [{"env_steps": 1000 * (i + 1), "test_success": c / 20, "test_successes": c, "test_episodes": 20}
                for i, c in enumerate(counts)]

    assert steps_to_reach(rows([10, 18, 18, 18]), 0.9) == 4000
    assert steps_to_reach(rows([10, 18, 18, 17]), 0.9) is None
    assert steps_to_reach(rows([10, 20, 17, 17]), 0.9) == 4000  # 54 of 60
    assert steps_to_reach(rows([20, 20, 20]), 1.0) == 3000 and steps_to_reach(rows([20, 20, 19]), 1.0) is None


def test_read_run_metrics_gives_older_runs_their_counts(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    cfg = config_to_dict(her_preset("FetchReach-v4"))
    (run / runs.CONFIG).write_text(json.dumps({"algo": "her", "env_id": "FetchReach-v4", "config": cfg}))
    runs.write_metrics([{"epoch": 1, "test_success": float(np.float32(0.9))}, {"epoch": 2, "test_success": 0.35}],
                       run / runs.METRICS)
    rows = runs.read_run_metrics(run)
    assert [(r["test_successes"], r["test_episodes"]) for r in rows] == [(18, 20), (7, 20)]
    runs.write_metrics([{"epoch": 1, "test_success": 0.333}], run / runs.METRICS)  # no count of 20 episodes
    with pytest.raises(runs.RunDirError, match="not a count of 20 episodes"):
        runs.read_run_metrics(run)


def test_every_variant_says_what_it_changes():
    assert all(v.about.strip() and v.name == name for name, v in VARIANTS.items())
    assert all(v.preset in ("fast", "cycle-targets", "report") for v in VARIANTS.values())


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_every_variant_builds_a_valid_config_and_its_command_builds_the_same(variant):
    """A typo in a variant fails here, not 40 minutes into its run; and the `her-lab train` command
    a run records makes exactly the config the runner trained with."""
    from her_lab import cli
    from her_lab.experiment import train_command

    job, = plan("FetchPickAndPlace-v4", [variant], [0], Path("unused"), cpus_per_run=2)
    assert (job.config.workers, job.config.torch_threads) == (2, 2)
    args = cli.build_parser().parse_args(train_command(job)[1:])
    assert cli.train_config(args) == job.config


def _pick_and_place_config(variant: str):
    return VARIANTS[variant].config("FetchPickAndPlace-v4")


def test_a_variant_is_its_preset_with_its_changes():
    from her_lab.her import GoalStrategy

    assert VARIANTS["default"].config("FetchPush-v4") == her_preset("FetchPush-v4")
    report = her_preset("FetchPickAndPlace-v4", "report")
    assert _pick_and_place_config("report+future") == report.replace(strategy=GoalStrategy.FUTURE, k=4)
    # the removals keep the recipe they were measured against: targets updated once per cycle
    assert _pick_and_place_config("final-k1") == her_preset("FetchPickAndPlace-v4", "cycle-targets").replace(
        strategy=GoalStrategy.FINAL, k=1)
    assert _pick_and_place_config("cycle-targets") == her_preset("FetchPickAndPlace-v4", "cycle-targets")
    assert _pick_and_place_config("default") == her_preset("FetchPickAndPlace-v4")


def test_build_config_errors_say_what_to_do():
    from her_lab.experiment import build_config

    with pytest.raises(ExperimentError, match="unknown HER preset 'fastest'"):
        build_config("FetchReach-v4", "fastest")
    with pytest.raises(ExperimentError, match="HERConfig has no field batchsize"):
        build_config("FetchReach-v4", changes={"batchsize": 64})
    with pytest.raises(ExperimentError, match="gamma must be in"):
        build_config("FetchReach-v4", assignments=["gamma=1.5"])
    with pytest.raises(ExperimentError, match="expected FIELD=VALUE"):
        build_config("Pendulum-v1", assignments=["strategy=final"])  # a HER field for a DDPG run


def test_report_networks_are_the_report_presets():
    cfg = _pick_and_place_config("report-networks")
    report, preset = her_preset("FetchPickAndPlace-v4", "report"), her_preset("FetchPickAndPlace-v4", "cycle-targets")
    fields = ("networks", "hidden_sizes", "critic_weight_decay")
    assert [getattr(cfg, f) for f in fields] == [getattr(report, f) for f in fields]
    assert [getattr(preset, f) for f in fields] != [getattr(report, f) for f in fields]
    assert cfg.replace(**{f: getattr(preset, f) for f in fields}) == preset


def test_paper_networks_and_critic_weight_decay_split_report_networks():
    both, layout, decay, preset = (_pick_and_place_config(v) for v in ("report-networks", "paper-networks", "critic-weight-decay", "cycle-targets"))
    assert (layout.networks, layout.hidden_sizes, layout.critic_weight_decay) == (both.networks, both.hidden_sizes, preset.critic_weight_decay)
    assert (decay.networks, decay.hidden_sizes, decay.critic_weight_decay) == (preset.networks, preset.hidden_sizes, both.critic_weight_decay)
    assert layout.replace(critic_weight_decay=both.critic_weight_decay) == both


def test_plan_refuses_unknown_variants_repeated_seeds_and_another_envs_runs(tmp_path):
    with pytest.raises(ExperimentError, match="unknown variant futur; choose from default"):
        plan("FetchReach-v4", ["futur"], [0], tmp_path)
    with pytest.raises(ExperimentError, match="seed 1 given twice"):
        plan("FetchReach-v4", ["default"], [0, 1, 1], tmp_path)
    (tmp_path / "default-seed0").mkdir()
    (tmp_path / "default-seed0" / runs.CONFIG).write_text(json.dumps({"env_id": "FetchPush-v4"}))
    with pytest.raises(ExperimentError, match="holds runs of FetchPush-v4"):
        plan("FetchReach-v4", ["default"], [0], tmp_path)


@pytest.mark.parametrize("args, message", [
    (["--address", "127.0.0.1:9"], "nothing answers there"),
    (["--address", "no-port-here"], "expected HOST:PORT"),
    (["--variants", "bogus"], "unknown variant bogus"),
    (["--seeds", "3", "3"], "seed 3 given twice"),
    (["--", "--epochs", "3"], "the sweep sets these itself"),
    (["--", "--set", "batchsize=64"], "expected FIELD=VALUE"),
    (["--", "--bogus"], "not `her-lab train` flags"),
])
def test_bad_sweep_input_is_one_line_exit_2_and_writes_nothing(tmp_path, args, message, capsys):
    from her_lab import cli

    out = tmp_path / "sweep"
    code = cli.main([*sweep_cmd(out), *args][3:])  # in this process: `her-lab` exits with what main returns
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert message in err
    assert not out.exists()


def _fake_run(out: Path, name: str, epochs: int, eval_epoch: int | None, env_id: str = "FetchReach-v4") -> None:
    run_dir = out / name
    run_dir.mkdir(parents=True)
    cfg = config_to_dict(her_preset(env_id).replace(epochs=epochs))
    (run_dir / runs.CONFIG).write_text(json.dumps({"algo": "her", "env_id": env_id, "config": cfg}))
    if eval_epoch is not None:
        (run_dir / FINAL_EVAL).write_text(json.dumps({"epoch": eval_epoch, "episodes": 4, "success_rate": 0.5}))


def test_a_sweep_for_more_seeds_summarises_the_runs_already_in_out(tmp_path):
    _fake_run(tmp_path, "default-seed3", epochs=3, eval_epoch=3)  # finished earlier: joins the summary
    _fake_run(tmp_path, "none-seed0", epochs=3, eval_epoch=3)  # another variant, finished: joins too
    _fake_run(tmp_path, "default-seed4", epochs=3, eval_epoch=None)  # never evaluated: left out
    _fake_run(tmp_path, "default-seed5", epochs=5, eval_epoch=3)  # stopped before its budget: left out
    _fake_run(tmp_path, "notes-and-plots", epochs=3, eval_epoch=3)  # not a run of the grid
    jobs = plan("FetchReach-v4", ["default"], [1, 0], tmp_path, eval_episodes=4)
    names = [j.name for j in with_earlier_runs(jobs, tmp_path)]
    assert names == ["default-seed0", "default-seed1", "default-seed3", "none-seed0"]
    # the summary's order is VARIANTS', not the order a sweep named them in
    jobs = plan("FetchReach-v4", ["none", "default"], [0], tmp_path, eval_episodes=4)
    assert [j.name for j in with_earlier_runs(jobs, tmp_path)] == ["default-seed0", "default-seed3", "none-seed0"]


def test_final_eval_keeps_the_goal_height_split_and_the_table_shows_it(tmp_path):
    """A PickAndPlace run's final_eval.json (and the zero action's do_nothing.json) keep the
    success on the goals in the air and on the others, adding up to the success rate; the
    summary lists them per seed (None for a seed without them) and the table gains their columns."""
    import shutil

    from her_lab.evaluate import evaluate_checkpoint
    from her_lab.experiment import do_nothing, evaluate_final, summarise, table

    jobs = plan("FetchPickAndPlace-v4", ["default"], [1], tmp_path, eval_episodes=4, epochs=44)
    jobs[0].run_dir.mkdir()
    shutil.copyfile(ROOT / "assets" / "checkpoints" / "FetchPickAndPlace-v4.pt", jobs[0].run_dir / runs.CHECKPOINT)
    runs.write_metrics([{"epoch": 44, "env_steps": 352_000, "test_success": 1.0, "wall_time": 60.0}],
                       jobs[0].run_dir / runs.METRICS)
    cached = evaluate_final(jobs[0])
    scored = evaluate_checkpoint(jobs[0].run_dir / runs.CHECKPOINT, 4, seed=0, workers=1)
    assert {k: cached[k] for k in ("success_rate", "air_goals", "success_air", "success_table")} == {
        k: scored[k] for k in ("success_rate", "air_goals", "success_air", "success_table")}
    assert json.loads((jobs[0].run_dir / FINAL_EVAL).read_text()) == cached
    n_air = cached["air_goals"]
    assert 0 < n_air < 4  # eval seed 0's first four goals lie on both sides
    rate = (cached["success_air"] * n_air + cached["success_table"] * (4 - n_air)) / 4
    assert rate == pytest.approx(cached["success_rate"])

    (tmp_path / "do_nothing.json").write_text(json.dumps({"episodes": 4, "seed": 0, "success_rate": 0.0}))
    idle_rate = do_nothing("FetchPickAndPlace-v4", tmp_path, 4)["success_rate"]  # a cache without the split: played again
    idle = json.loads((tmp_path / "do_nothing.json").read_text())
    assert idle["air_goals"] == n_air and idle["success_air"] == 0.0 and idle["success_rate"] == idle_rate
    summary = summarise("FetchPickAndPlace-v4", jobs, tmp_path, 4)
    s = summary["variants"]["default"]
    assert (s["air_goals"], s["success_air"], s["success_table"]) == (n_air, [cached["success_air"]],
                                                                       [cached["success_table"]])
    assert summary["do_nothing_by_goal_height"]["success_air"] == 0.0
    older = {k: v for k, v in s.items() if k not in ("air_goals", "success_air", "success_table")}
    text = table({**summary, "variants": {"default": s, "older": older}})
    assert "| on the goals in the air | on the others |" in text
    assert f"{cached['success_air']:.2f} ({n_air}) | {cached['success_table']:.2f} ({4 - n_air})" in text
    assert "| `older` | 1 | " in text and "| - | - |" in text  # runs evaluated without the split
    assert all(line.count("|") == text.splitlines()[0].count("|") for line in text.splitlines() if line.startswith("|"))
    assert "0.00 on the goals in the air" in text.splitlines()[-1]


# --------------------------------------------------------------------------- a real grid on Ray
@pytest.mark.slow
def test_sweep_grid_on_local_ray_resumes_after_a_kill(tmp_path):
    out = tmp_path / "sweep"
    # Kill the whole sweep (driver, Ray, the runs) once the first run has checkpointed an epoch.
    proc = subprocess.Popen([*sweep_cmd(out, "--epochs", "3"), *TINY], cwd=ROOT, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        assert wait_for(lambda: any(out.glob("*/" + runs.CHECKPOINT)), timeout=300, interval=0.2), "no run checkpointed"
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert not (out / SUMMARY).exists()
    killed = [d for d in out.iterdir() if (d / runs.CHECKPOINT).exists() and not (d / FINAL_EVAL).exists()]
    assert killed, "the kill came after every run had finished"

    done = subprocess.run([*sweep_cmd(out, "--epochs", "3"), *TINY], capture_output=True, text=True, timeout=600,
                          cwd=ROOT)
    assert done.returncode == 0, done.stdout + done.stderr
    for run_dir in killed:  # resumed from its checkpoint, not started again
        assert any(line.endswith("--resume") for line in (run_dir / "train.log").read_text().splitlines())
    summary = json.loads((out / SUMMARY).read_text())
    assert summary["backend"] == "ray" and summary["env_id"] == "FetchReach-v4" and not summary["failed"]
    assert set(summary["variants"]) == {"default", "none"}
    for variant, s in summary["variants"].items():
        assert s["seeds"] == [0, 1]
        evals = [json.loads((out / f"{variant}-seed{seed}" / FINAL_EVAL).read_text()) for seed in (0, 1)]
        assert s["final_success"] == [e["success_rate"] for e in evals]
        assert all(e["epoch"] == 3 and e["episodes"] == 4 for e in evals)
        assert s["iqm"] == pytest.approx(iqm(s["final_success"]))
        assert (s["ci_low"], s["ci_high"]) == pytest.approx(bootstrap_ci(s["final_success"]))
        for seed, steps in zip((0, 1), s["steps_to_0.9"], strict=True):
            assert steps == steps_to_reach(runs.read_metrics(out / f"{variant}-seed{seed}" / runs.METRICS), 0.9)
        rows = runs.read_metrics(out / f"{variant}-seed0" / runs.METRICS)
        assert [r["epoch"] for r in rows] == [1.0, 2.0, 3.0]  # a resumed run has each epoch once
    assert (out / "summary.png").stat().st_size > 0
    assert 0 <= summary["do_nothing_success"] <= 1

    # A third call trains nothing: every run is finished at this budget.
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("*/" + runs.CHECKPOINT)}
    again = subprocess.run([*sweep_cmd(out, "--epochs", "3"), *TINY], capture_output=True, text=True, timeout=300,
                           cwd=ROOT)
    assert again.returncode == 0 and "(done before)" in again.stdout
    assert stamps == {p: p.stat().st_mtime_ns for p in out.glob("*/" + runs.CHECKPOINT)}


def test_summarise_only_rewrites_the_summary_from_the_runs_and_trains_nothing(tmp_path, capsys):
    """`her-lab sweep ENV --out OUT --summarise-only`: the measures recomputed from each run's
    metrics (here a float32 0.9 that an older summary missed), the commands kept on record."""
    from her_lab import cli
    from her_lab import sweep as sweep_mod

    out = tmp_path / "grid"
    run = out / "default-seed0"
    run.mkdir(parents=True)
    cfg = config_to_dict(her_preset("FetchReach-v4").replace(epochs=4, workers=1))
    (run / "config.json").write_text(json.dumps({"algo": "her", "env_id": "FetchReach-v4", "config": cfg}))
    stored = float(np.float32(0.9))
    lines = ["epoch,env_steps,wall_time,test_success"] + [
        f"{e},{1000 * e},{60 * e},{s!r}" for e, s in enumerate([0.5, stored, stored, stored], start=1)]
    (run / "metrics.csv").write_text("\n".join(lines) + "\n")
    (run / "final_eval.json").write_text(json.dumps({"epoch": 4, "episodes": 100, "success_rate": 1.0,
                                                     "env_steps": 4000}))
    (out / "do_nothing.json").write_text(json.dumps({"episodes": 100, "seed": 0, "success_rate": 0.03}))
    old = {"command": "her-lab sweep FetchReach-v4 --out grid", "commands": ["her-lab sweep FetchReach-v4 --out grid"],
           "env_id": "FetchReach-v4", "failed": {}, "sweep_minutes": 3.0,
           "variants": {"default": {"steps_to_0.9": [None], "train_args": ["--set", "workers=2"]}}}
    (out / "summary.json").write_text(json.dumps(old))
    assert cli.main(["sweep", "FetchReach-v4", "--out", str(out), "--summarise-only"]) == 0
    new = json.loads((out / "summary.json").read_text())
    assert new["variants"]["default"]["steps_to_0.9"] == [4000.0]
    assert new["variants"]["default"]["minutes_to_0.9"] == [4.0]
    assert new["variants"]["default"]["train_args"] == ["--set", "workers=1"]  # from its config
    assert new["commands"] == old["commands"] and new["sweep_minutes"] == 3.0
    assert (out / "summary.png").exists()
    assert "4k" in capsys.readouterr().out
    with pytest.raises(ExperimentError, match="not FetchPush-v4"):
        sweep_mod.resummarise("FetchPush-v4", out)
    with pytest.raises(ExperimentError, match="run the sweep first"):
        sweep_mod.resummarise("FetchReach-v4", tmp_path)


# --------------------------------------------------------------------------- the other backends
TINY_CHANGES = {"cycles": 2, "episodes_per_cycle": 2, "n_batches": 5, "batch_size": 64, "test_episodes": 2}


def test_serial_and_in_process_backends_write_the_same_runs(tmp_path):
    """`her-lab sweep --backend serial` (child processes, no Ray) and the notebooks' in-process
    backend train the same config into the same run directory: every metric but the clock equal."""
    from her_lab import cli, experiment

    out = tmp_path / "serial"
    code = cli.main(["sweep", "FetchReach-v4", "--variants", "none", "--seeds", "0", "--epochs", "2", "--out", str(out),
                     "--eval-episodes", "2", "--backend", "serial", "--no-progress", *TINY])
    assert code == 0
    summary = json.loads((out / SUMMARY).read_text())
    assert summary["backend"] == "serial" and summary["variants"]["none"]["seeds"] == [0]
    job, = plan("FetchReach-v4", ["none"], [0], out, epochs=2, overrides=TINY_CHANGES, eval_episodes=2)
    recorded = runs.read_config(job.run_dir)["command"].split()
    assert recorded == experiment.train_command(job)[:-1] + ["--force"]  # the command that made it, as run
    assert experiment.finished(job)["episodes"] == 2

    in_process, = plan("FetchReach-v4", ["none"], [0], tmp_path / "in-process", epochs=2, overrides=TINY_CHANGES,
                       eval_episodes=2)
    result, = experiment.run_jobs([in_process], backend="in-process", progress=False)
    assert result["ok"] and result["final_success"] == experiment.finished(job)["success_rate"]
    a, b = runs.read_run_metrics(job.run_dir), result["metrics"]
    assert [{k: v for k, v in r.items() if k != "wall_time"} for r in a] == [
        {k: v for k, v in r.items() if k != "wall_time"} for r in b]
    assert b[-1]["test_episodes"] == 2
    scored = (in_process.run_dir / FINAL_EVAL).stat().st_mtime_ns
    again, = experiment.run_jobs([in_process], backend="in-process", progress=False)  # finished: nothing redone
    assert again["skipped"] and again["metrics"] == b and (in_process.run_dir / FINAL_EVAL).stat().st_mtime_ns == scored


def test_backends_refuse_what_they_cannot_run(tmp_path):
    from her_lab import experiment

    jobs = plan("FetchReach-v4", ["none"], [0], tmp_path)
    with pytest.raises(ExperimentError, match="unknown backend 'slurm'"):
        experiment.run_jobs(jobs, backend="slurm")
    with pytest.raises(ExperimentError, match="only with the in-process backend"):
        experiment.run_jobs(jobs, backend="serial", samplers={"none": print})
    with pytest.raises(ExperimentError, match="with the ray backend"):
        experiment.run_jobs(jobs, backend="serial", address="127.0.0.1:6379")
    assert not any(tmp_path.iterdir())
