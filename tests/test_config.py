import json
from pathlib import Path

import numpy as np
import pytest

from her_lab.config import HERConfig, config_from_dict, config_to_dict, ddpg_preset, her_preset
from her_lab.noise import NoiseKind

ROOT = Path(__file__).resolve().parents[1]


def test_ddpg_paper_preset_is_the_reports_numbers():
    cfg = ddpg_preset("paper")
    assert (cfg.actor_lr, cfg.critic_lr, cfg.critic_weight_decay) == (1e-4, 1e-3, 1e-2)
    assert (cfg.gamma, cfg.tau, cfg.batch_size, cfg.buffer_size) == (0.99, 1e-3, 64, 1_000_000)
    assert cfg.noise == NoiseKind.OU and cfg.noise_sigma == 0.2 and cfg.ou_theta == 0.15
    assert cfg.hidden_sizes == (400, 300)


def test_her_presets():
    paper = her_preset("FetchPush-v4", "paper")
    assert (paper.cycles, paper.episodes_per_cycle, paper.n_batches, paper.batch_size) == (50, 16, 40, 128)
    assert (paper.polyak, paper.actor_lr, paper.buffer_size) == (0.95, 1e-3, 1_000_000)
    # the HER paper's appendix A: 3x64 networks, 20% random actions, noise of 5% of the range [-1, 1]
    assert (paper.hidden_sizes, paper.random_eps, paper.noise_eps) == ((64, 64, 64), 0.2, 0.1)
    base = her_preset("FetchPush-v4", "baselines")
    assert base.hidden_sizes == (256, 256, 256) and base.batch_size == 256 and base.k == 4
    assert (base.gamma, base.action_l2, base.random_eps, base.noise_eps) == (0.98, 1.0, 0.3, 0.2)
    assert her_preset("FetchPickAndPlace-v4").grasped_start_prob > 0
    assert her_preset("FetchPickAndPlace-v4", "paper").grasped_start_prob == 0


def test_unknown_presets_name_the_choices():
    with pytest.raises(KeyError, match="paper"):
        ddpg_preset("turbo")
    with pytest.raises(KeyError, match="baselines"):
        her_preset("FetchPush-v4", "turbo")


def test_config_validation():
    with pytest.raises(ValueError, match="unknown goal strategy"):
        HERConfig(strategy="best")
    with pytest.raises(ValueError, match="multiple of"):
        HERConfig(episodes_per_cycle=3, workers=2)
    assert HERConfig(k=4).relabel_probability == pytest.approx(0.8)
    assert HERConfig(strategy="none").relabel_probability == 0.0


def test_config_dict_round_trip():
    for cfg, kind in ((ddpg_preset("fast"), "ddpg"), (her_preset("FetchReach-v4"), "her")):
        assert config_from_dict(kind, config_to_dict(cfg)) == cfg
    with pytest.raises(ValueError, match="unknown fields"):
        config_from_dict("her", {"lr": 1})


def test_strategy_is_a_goal_strategy_and_older_configs_still_load():
    from her_lab.her import GoalStrategy
    from her_lab.runs import load_checkpoint

    assert HERConfig().strategy is GoalStrategy.FUTURE
    assert HERConfig(strategy="final").strategy is GoalStrategy.FINAL  # a name, as config.json has it
    assert her_preset("FetchPush-v4").replace(strategy="none").strategy is GoalStrategy.NONE
    data = config_to_dict(her_preset("FetchPush-v4", "report"))
    assert data["strategy"] == "final" and type(data["strategy"]) is str  # JSON as before
    assert config_from_dict("her", data).strategy is GoalStrategy.FINAL
    for path in sorted(ROOT.glob("assets/checkpoints/Fetch*/config.json")):  # shipped runs' config.json
        saved = json.loads(path.read_text())["config"]
        assert isinstance(saved["strategy"], str)
        assert config_from_dict("her", saved).strategy is GoalStrategy.parse(saved["strategy"])
    ckpt = load_checkpoint(ROOT / "assets" / "checkpoints" / "FetchReach-v4.pt")
    assert config_from_dict("her", ckpt["config"]).strategy is GoalStrategy.FUTURE


def test_a_cycle_splits_evenly_over_the_envs():
    with pytest.raises(ValueError, match=r"multiple of workers x envs_per_worker \(2 x 3\)"):
        her_preset("FetchPush-v4").replace(envs_per_worker=3)
    # the tuned presets step all of a cycle's episodes in one round, whatever the cycle
    for env_id in ("FetchReach-v4", "FetchPush-v4", "FetchPickAndPlace-v4"):
        cfg = her_preset(env_id)
        assert cfg.envs_per_worker == 0 and cfg.num_envs == cfg.episodes_per_cycle
        assert cfg.replace(episodes_per_cycle=1, workers=1).num_envs == 1
    assert her_preset("FetchPush-v4").replace(envs_per_worker=1).num_envs == 2  # rounds of one env per worker
    # a checkpoint from before the field existed loads with one env per worker, as it was made
    old = config_to_dict(her_preset("FetchPush-v4"))
    del old["envs_per_worker"]
    assert config_from_dict("her", old).envs_per_worker == 1


def test_report_preset_is_the_report_read_literally():
    from her_lab.goal_agent import GoalAgent
    from her_lab.her import GoalStrategy
    from her_lab.networks import PaperCritic

    cfg = her_preset("FetchPickAndPlace-v4", "report")
    # what the report says: its HER loop, `final` with one extra goal, its DDPG networks
    assert (cfg.episodes_per_cycle, cfg.n_batches, cfg.batch_size, cfg.polyak) == (16, 40, 128, 0.95)
    assert (cfg.actor_lr, cfg.critic_lr, cfg.buffer_size, cfg.gamma) == (1e-3, 1e-3, 1_000_000, 0.99)
    assert (cfg.strategy, cfg.k, cfg.relabel_probability) == (GoalStrategy.FINAL, 1, 0.5)
    assert (cfg.networks, cfg.hidden_sizes, cfg.critic_weight_decay) == ("paper", (400, 300), 1e-2)
    # what it does not say, assumed with the plain choice of its time
    assert not cfg.normalize and cfg.terminal_on_timeout and not cfg.clip_return
    assert (cfg.random_eps, cfg.action_l2, cfg.grasped_start_prob) == (0.0, 0.0, 0.0)
    # her_lab's PickAndPlace budget: 560k env steps
    assert cfg.epochs * cfg.cycles * cfg.episodes_per_cycle * 50 == 560_000
    agent = GoalAgent(cfg, 25, 3, -np.ones(4), np.ones(4))
    assert isinstance(agent.ddpg.critic, PaperCritic)
    assert agent.ddpg.critic.fc2.in_features == 400 + 4  # the action joins at the second layer
    assert agent.ddpg.critic_opt.param_groups[0]["weight_decay"] == 1e-2
    assert agent.ddpg.target_clip is None


def test_report_preset_is_what_the_shipped_report_runs_trained_with():
    """The 560k-step runs under assets/ablations/ were made with this preset: it must not drift
    from the config they recorded (apart from the run's layout, workers and threads; fields
    added since, such as fetch_lookups, are not in those records)."""
    now = config_to_dict(her_preset("FetchPickAndPlace-v4", "report"))
    for seed in (0, 1, 2):
        path = ROOT / f"assets/ablations/FetchPickAndPlace-v4/report-seed{seed}/config.json"
        recorded = json.loads(path.read_text())
        assert recorded["command"].startswith("her-lab train FetchPickAndPlace-v4 --preset report "), path
        fields = set(recorded["config"]) - {"workers", "torch_threads"}
        assert fields <= set(now), f"{path} has fields the preset no longer has: {sorted(fields - set(now))}"
        assert {k: now[k] for k in fields} == {k: recorded["config"][k] for k in fields}, path


def test_cycle_targets_is_the_tuned_preset_with_targets_once_per_cycle():
    """PickAndPlace's preset updates its targets after every update; "cycle-targets" is the same
    recipe with one target update per cycle (and its 70 epochs), what the seed sweep under
    assets/recipes/ and notebook 5's removals trained with. Reach and Push have one recipe."""
    fast, cycle = her_preset("FetchPickAndPlace-v4"), her_preset("FetchPickAndPlace-v4", "cycle-targets")
    assert (fast.target_update_every, fast.epochs) == (1, 44)
    assert cycle == fast.replace(target_update_every=0, epochs=70)
    for env_id in ("FetchReach-v4", "FetchPush-v4"):
        assert her_preset(env_id, "cycle-targets") == her_preset(env_id)
    now = config_to_dict(cycle)
    for seed in range(5):
        recorded = json.loads((ROOT / f"assets/recipes/FetchPickAndPlace-v4/default-seed{seed}/config.json").read_text())
        fields = set(recorded["config"]) - {"workers", "torch_threads", "envs_per_worker"}
        assert {k: now[k] for k in fields} == {k: recorded["config"][k] for k in fields}, seed


def test_paper_networks_need_two_hidden_layers():
    with pytest.raises(ValueError, match="two hidden layers"):
        HERConfig(networks="paper")
    with pytest.raises(ValueError, match="'mlp' or 'paper'"):
        HERConfig(networks="cnn")


def test_a_layout_that_would_repeat_training_episode_seeds_is_refused():
    cfg = her_preset("FetchPickAndPlace-v4")  # 16 episodes a cycle
    with pytest.raises(ValueError, match="2 rounds of 8 envs per cycle would start some training episodes"):
        cfg.replace(envs_per_worker=4)  # 2 x 4 envs: round 1's seeds 7..14 overlap round 0's 0..7
    with pytest.raises(ValueError, match="16 rounds of 1 envs"):
        cfg.replace(workers=1, envs_per_worker=1)  # offsets up to 105 reach the next cycle's (97 on)
    assert cfg.replace(envs_per_worker=1).num_envs == 2  # 8 rounds of 2: offsets 0..50, all distinct
    assert cfg.replace(workers=1).num_envs == 16  # one round
