"""The course notebooks: their exercise checks, their committed outputs, and nbval runs.

``HER_LAB_BUDGET=ci python -m pytest --nbval-lax notebooks`` is what runs the notebooks, with
the reference solutions in place of the exercise stubs (notebooks/conftest.py sets
HER_LAB_SOLUTIONS=1); the slow tests here run it (one notebook each) so that ``make test``
covers them too.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from her_lab import course, critic_targets, sample_her_batch, stats
from her_lab.her import HERBatch
from her_lab.rollout import collect_goal_episodes, concat_episodes

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))


# ----------------------------------------------------------------------------- check functions
@torch.no_grad()
def _soft_update_ok(target, source, tau):
    for t, s in zip(target.parameters(), source.parameters()):
        t.copy_(tau * s + (1 - tau) * t)


@torch.no_grad()
def _soft_update_swapped(target, source, tau):
    for t, s in zip(target.parameters(), source.parameters()):
        t.copy_((1 - tau) * s + tau * t)


def _soft_update_without_no_grad(target, source, tau):
    for t, s in zip(target.parameters(), source.parameters()):
        t.copy_(tau * s + (1 - tau) * t)


def _soft_update_not_in_place(target, source, tau):
    for t, s in zip(target.parameters(), source.parameters()):
        t = tau * s + (1 - tau) * t  # noqa: F841 (the bug under test)


def _not_written(*args):
    raise NotImplementedError("write me")


def _future_including_t(t, horizon, rng):
    return rng.integers(t, horizon + 1)


def _future_without_final(t, horizon, rng):
    return np.minimum(rng.integers(t + 1, horizon + 1), horizon - 1)


def _episode_strategy(t, horizon, rng):
    return rng.integers(0, horizon + 1, size=len(t))


def _relabel(buffer, batch_size, k, reward_fn, rng, steps="future", reward_of="next", keep_share=None):
    """A hand-written 'future' sampler with one switchable mistake, for check_her_batch."""
    T = buffer.horizon
    ep = rng.integers(0, buffer.n_episodes, size=batch_size)
    t = rng.integers(0, T, size=batch_size)
    goal = buffer.g[ep, t].copy()
    relabelled = rng.random(batch_size) < (k / (1 + k) if keep_share is None else 1 - keep_share)
    j = {"future": lambda: rng.integers(t + 1, T + 1), "past": lambda: rng.integers(0, t + 1),
         "episode": lambda: rng.integers(0, T + 1, size=batch_size)}[steps]()
    goal[relabelled] = buffer.ag[ep[relabelled], j[relabelled]]
    achieved = buffer.ag[ep, t + 1] if reward_of != "current" else buffer.ag[ep, t]
    reward = reward_fn(achieved, buffer.g[ep, t] if reward_of == "original" else goal, None).astype(np.float32)
    return HERBatch(obs=buffer.obs[ep, t], act=buffer.act[ep, t], goal=goal, next_obs=buffer.obs[ep, t + 1],
                    next_ag=buffer.ag[ep, t + 1], reward=reward, episode=ep, t=t, relabelled=relabelled,
                    goal_episode=np.where(relabelled, ep, -1), goal_step=np.where(relabelled, j, -1))


def _relabel_ok(buffer, batch_size, k, reward_fn, rng):
    return _relabel(buffer, batch_size, k, reward_fn, rng)


def _relabel_reward_from_ag_t(buffer, batch_size, k, reward_fn, rng):
    return _relabel(buffer, batch_size, k, reward_fn, rng, reward_of="current")


def _relabel_reward_of_original_goal(buffer, batch_size, k, reward_fn, rng):
    return _relabel(buffer, batch_size, k, reward_fn, rng, reward_of="original")


def _relabel_from_the_past(buffer, batch_size, k, reward_fn, rng):
    return _relabel(buffer, batch_size, k, reward_fn, rng, steps="past")


def _relabel_swapped_probability(buffer, batch_size, k, reward_fn, rng):
    return _relabel(buffer, batch_size, k, reward_fn, rng, keep_share=k / (1 + k))


CASES = [
    (course.check_soft_update, _soft_update_ok, True),
    (course.check_soft_update, _soft_update_swapped, False),
    (course.check_soft_update, _soft_update_not_in_place, False),
    (course.check_soft_update, _soft_update_without_no_grad, False),
    (course.check_critic_targets, lambda r, q, g, d: r + g * (1 - d) * q, True),
    (course.check_critic_targets, lambda r, q, g, d: (r + g * (1 - d) * q).numpy(), True),
    (course.check_critic_targets, lambda r, q, g, d: r + g * q, False),
    (course.check_critic_targets, lambda r, q, g, d: r + g * d * q, False),
    (course.check_clipped_targets, lambda r, q, g: (r + g * q).clamp(-1 / (1 - g), 0), True),
    (course.check_clipped_targets, lambda r, q, g: np.clip((r + g * q).numpy(), -1 / (1 - g), 0), True),
    (course.check_clipped_targets, lambda r, q, g: r + g * q, False),
    (course.check_clipped_targets, lambda r, q, g: r + g * q.clamp(-1 / (1 - g), 0), False),
    (course.check_clipped_targets, lambda r, q, g: (r + g * q).clamp(max=0), False),
    (course.check_clipped_targets, lambda r, q, g: (r + g * q).clamp(-50, 0), False),
    (course.check_future_strategy, lambda t, horizon, rng: rng.integers(t + 1, horizon + 1), True),
    (course.check_future_strategy,
     lambda t, horizon, rng: t + 1 + (rng.random(len(t)) * (horizon - t)).astype(int), True),
    (course.check_future_strategy, _future_including_t, False),
    (course.check_future_strategy, _future_without_final, False),
    (course.check_future_strategy, _episode_strategy, False),
    (course.check_future_strategy, lambda t, horizon, rng: np.full(len(t), horizon), False),
    (course.check_reward_function, lambda a, g: -(np.linalg.norm(a - g, axis=-1) > 0.05).astype(np.float32), True),
    (course.check_reward_function, lambda a, g: -(np.linalg.norm(a - g, axis=-1) <= 0.05).astype(float), False),
    (course.check_reward_function, lambda a, g: -(np.linalg.norm(a - g, axis=-1) > 0.1).astype(float), False),
    (course.check_reward_function, lambda a, g: -float(np.linalg.norm(a - g) > 0.05), False),
    (course.check_normalize,
     lambda x, seen, eps, clip: np.clip((x - seen.mean(0)) / np.maximum(seen.std(0), eps), -clip, clip), True),
    (course.check_normalize, lambda x, seen, eps, clip: (x - seen.mean(0)) / np.maximum(seen.std(0), eps), False),
    (course.check_normalize,
     lambda x, seen, eps, clip: np.clip((x - seen.mean(0)) / np.maximum(seen.std(0, ddof=1), eps), -clip, clip),
     False),
    (course.check_her_batch, lambda b, n, k, fn, rng: sample_her_batch(b, n, "future", k, fn, rng), True),
    (course.check_her_batch, _relabel_ok, True),
    (course.check_her_batch, _relabel_reward_from_ag_t, False),
    (course.check_her_batch, _relabel_reward_of_original_goal, False),
    (course.check_her_batch, _relabel_from_the_past, False),
    (course.check_her_batch, _relabel_swapped_probability, False),
    (course.check_her_batch, lambda b, n, k, fn, rng: sample_her_batch(b, n, "final", k, fn, rng), False),
    (course.check_her_batch, lambda b, n, k, fn, rng: sample_her_batch(b, n, "random", k, fn, rng), False),
]


# ----------------------------------------------------------------------------- the whole pieces
def _ddpg_step(actor, critic, actor_target, critic_target, actor_opt, critic_opt, batch, gamma, *,
               targets="target", mask=True, actor_first=False, actor_sign=1.0, zero_grad=True, buffer_actions=False):
    """Lines 12-14 written out by hand, with one switchable mistake, for check_ddpg_update."""
    obs, act, rew, next_obs = batch["obs"], batch["act"], batch["reward"], batch["next_obs"]
    q_net, mu_net = (critic_target, actor_target) if targets == "target" else (critic, actor)

    def critic_step():
        with torch.no_grad():
            y = critic_targets(rew, q_net(next_obs, mu_net(next_obs)), gamma, batch["terminated"] if mask else None)
        if zero_grad:
            critic_opt.zero_grad()
        (y - critic(obs, act)).pow(2).mean().backward()
        critic_opt.step()

    def actor_step():
        critic.requires_grad_(False)
        loss = -actor_sign * critic(obs, act if buffer_actions else actor(obs)).mean()
        actor_opt.zero_grad()
        if loss.requires_grad:
            loss.backward()
        actor_opt.step()
        critic.requires_grad_(True)

    for step in ((actor_step, critic_step) if actor_first else (critic_step, actor_step)):
        step()


def _ddpg_variant(**mistake):
    return lambda *args: _ddpg_step(*args, **mistake)


def _tensors_ok(agent, batch):
    return {"obs": torch.from_numpy(agent.inputs(batch.obs, batch.goal)), "act": torch.from_numpy(batch.act),
            "reward": torch.from_numpy(batch.reward), "next_obs": torch.from_numpy(agent.inputs(batch.next_obs, batch.goal))}


def _tensors_raw(agent, batch):
    return {**_tensors_ok(agent, batch), "obs": torch.from_numpy(np.concatenate([batch.obs, batch.goal], -1))}


def _tensors_next_ag(agent, batch):
    return {**_tensors_ok(agent, batch), "next_obs": torch.from_numpy(agent.inputs(batch.next_obs, batch.next_ag))}


def _tensors_swapped(agent, batch):
    return {**_tensors_ok(agent, batch),
            "obs": torch.from_numpy(np.concatenate([agent.g_norm.normalize(batch.goal),
                                                    agent.o_norm.normalize(batch.obs)], -1))}


def _tensors_float64(agent, batch):
    return {**_tensors_ok(agent, batch), "reward": torch.from_numpy(batch.reward.astype(np.float64))}


def _cycle(agent, cfg, envs, buffer, reward_fn, rng, horizon, episode_seed, *, explore=True, store=True,
           relabel_for_norm=True, targets_every_step=False, targets=True):
    """One cycle written out by hand, with one switchable mistake, for check_cycle."""
    def behaviour(o, g):
        return agent.act(o, g, explore=explore, rng=rng)

    episodes = concat_episodes([collect_goal_episodes(envs, behaviour, horizon, seed=episode_seed + 7 * i)
                                for i in range(cfg.episodes_per_cycle // cfg.num_envs)])
    if not store:
        return
    slots = buffer.store(episodes)
    fresh = sample_her_batch(buffer, len(slots) * horizon, cfg.strategy if relabel_for_norm else "none", cfg.k,
                             reward_fn, rng, slots)
    agent.update_normalizers(fresh)
    for _ in range(cfg.n_batches):
        agent.learn(sample_her_batch(buffer, cfg.batch_size, cfg.strategy, cfg.k, reward_fn, rng))
        if targets_every_step:
            agent.update_targets()
    if targets and not targets_every_step:
        agent.update_targets()


def _cycle_variant(**mistake):
    return lambda *args: _cycle(*args, **mistake)


def _verdict_by_iqm(mine, baseline):
    return "mine" if mine[0] > baseline[0] else "baseline"


def _verdict_ok(mine, baseline):
    return "mine" if mine[1] > baseline[2] else "baseline" if baseline[1] > mine[2] else "undecided"


def _reward_of(batch):
    return np.asarray(_REWARD(batch.next_ag, batch.goal, None), dtype=np.float32)


def _sampler_reward_from_ag_t(buffer, n, rng):
    batch = sample_her_batch(buffer, n, "future", 4, _REWARD, rng)
    batch.reward = np.asarray(_REWARD(buffer.ag[batch.episode, batch.t], batch.goal, None), dtype=np.float32)
    return batch


def _sampler_wrong_next_obs(buffer, n, rng):
    batch = sample_her_batch(buffer, n, "future", 4, _REWARD, rng)
    batch.next_obs = buffer.obs[batch.episode, batch.t]
    return batch


def _sampler_as_dict(buffer, n, rng):
    return vars(sample_her_batch(buffer, n, "future", 4, _REWARD, rng))


_REWARD = course._fetch_reward("FetchReach-v4")
# check_cycle runs cycles of a small learner (seconds each): its right answer stays in make test-fast,
# the wrong ones run in make test.
TRAINS = pytest.mark.slow

WHOLE_PIECES = [
    (course.check_ddpg_update, _ddpg_variant(), True),
    (course.check_ddpg_update, _ddpg_variant(targets="online"), False),
    (course.check_ddpg_update, _ddpg_variant(mask=False), False),
    (course.check_ddpg_update, _ddpg_variant(actor_first=True), False),
    (course.check_ddpg_update, _ddpg_variant(actor_sign=-1.0), False),
    (course.check_ddpg_update, _ddpg_variant(zero_grad=False), False),
    (course.check_ddpg_update, _ddpg_variant(buffer_actions=True), False),
    (course.check_relabel_batch, lambda b, n, s, k, fn, rng: sample_her_batch(b, n, s, k, fn, rng), True),
    (course.check_relabel_batch, lambda b, n, s, k, fn, rng: sample_her_batch(b, n, "future", k, fn, rng), False),
    (course.check_relabel_batch,
     lambda b, n, s, k, fn, rng: sample_her_batch(b, n, "episode" if s == "random" else s, k, fn, rng), False),
    (course.check_relabel_batch,
     lambda b, n, s, k, fn, rng: sample_her_batch(b, n, "future" if s == "none" else s, k, fn, rng), False),
    (course.check_relabel_batch, lambda b, n, s, k, fn, rng: _relabel(b, n, k, fn, rng, reward_of="current"), False),
    (course.check_goal_tensors, _tensors_ok, True),
    (course.check_goal_tensors, _tensors_raw, False),
    (course.check_goal_tensors, _tensors_next_ag, False),
    (course.check_goal_tensors, _tensors_swapped, False),
    (course.check_goal_tensors, _tensors_float64, False),
    (course.check_cycle, _cycle_variant(), True),
    pytest.param(course.check_cycle, _cycle_variant(explore=False), False, marks=TRAINS),
    pytest.param(course.check_cycle, _cycle_variant(store=False), False, marks=TRAINS),
    pytest.param(course.check_cycle, _cycle_variant(relabel_for_norm=False), False, marks=TRAINS),
    pytest.param(course.check_cycle, _cycle_variant(targets_every_step=True), False, marks=TRAINS),
    pytest.param(course.check_cycle, _cycle_variant(targets=False), False, marks=TRAINS),
    (course.check_strategy_sampler, lambda b, n, rng: sample_her_batch(b, n, "future", 4, _REWARD, rng), True),
    (course.check_strategy_sampler, lambda b, n, rng: sample_her_batch(b, n, "random", 1, _REWARD, rng), True),
    (course.check_strategy_sampler, lambda b, n, rng: sample_her_batch(b, n, "none", 4, _REWARD, rng), False),
    (course.check_strategy_sampler, _sampler_reward_from_ag_t, False),
    (course.check_strategy_sampler, _sampler_wrong_next_obs, False),
    (course.check_strategy_sampler, _sampler_as_dict, False),
    (course.check_summary, lambda v: (stats.iqm(v), *stats.bootstrap_ci(v)), True),
    (course.check_summary, lambda v: (stats.iqm(v), *stats.bootstrap_ci(v, seed=7)), True),
    (course.check_summary, lambda v: (float(np.mean(v)), *stats.bootstrap_ci(v)), False),
    (course.check_summary, lambda v: (float(np.median(v)), *stats.bootstrap_ci(v)), False),
    (course.check_summary, lambda v: (stats.iqm(v), *np.percentile(v, [2.5, 97.5])), False),
    (course.check_verdict, _verdict_ok, True),
    (course.check_verdict, _verdict_by_iqm, False),
    (course.check_verdict, lambda m, b: _verdict_ok(b, m), False),
    (course.check_verdict, lambda m, b: "undecided", False),
    (course.check_predictions, lambda: {"future": 0.9, "final": 0.5}, True),
    (course.check_predictions, lambda: {"future": 0.9}, False),
    (course.check_predictions, lambda: {"future": 0.9, "final": 90}, False),
    (course.check_predictions, lambda: {"future": 0.9, "final": None}, False),
    (course.check_predictions, lambda: [0.9, 0.5], False),
]


@pytest.mark.parametrize("check, answer, correct", WHOLE_PIECES)
def test_whole_piece_checks_accept_right_and_reject_wrong_answers(check, answer, correct, capsys):
    kwargs = {"variants": ["future", "final"]} if check is course.check_predictions else {}
    check(answer, **kwargs)
    out = capsys.readouterr().out.strip()
    assert out.startswith("PASS: " if correct else "FAIL: "), out
    assert "\n" not in out, "a check prints exactly one line"
    if not correct:
        with pytest.raises(AssertionError):
            check(answer, raise_on_fail=True, **kwargs)


@pytest.mark.parametrize("check, answer, hint", [
    (course.check_ddpg_update, _ddpg_variant(targets="online"), "TARGET networks"),
    (course.check_ddpg_update, _ddpg_variant(mask=False), "1 - batch['terminated']"),
    (course.check_ddpg_update, _ddpg_variant(actor_first=True), "update the critic first"),
    (course.check_ddpg_update, _ddpg_variant(actor_sign=-1.0), "wrong way"),
    (course.check_ddpg_update, _ddpg_variant(zero_grad=False), "zero_grad"),
    (course.check_ddpg_update, _ddpg_variant(buffer_actions=True), "did not move"),
    (course.check_relabel_batch,
     lambda b, n, s, k, fn, rng: sample_her_batch(b, n, "future" if s == "none" else s, k, fn, rng), "never relabels"),
    (course.check_goal_tensors, _tensors_raw, "not normalised"),
    (course.check_goal_tensors, _tensors_next_ag, "same g"),
    (course.check_goal_tensors, _tensors_swapped, "swapped"),
    pytest.param(course.check_cycle, _cycle_variant(explore=False), "explore=True", marks=TRAINS),
    pytest.param(course.check_cycle, _cycle_variant(store=False), "buffer.store", marks=TRAINS),
    pytest.param(course.check_cycle, _cycle_variant(relabel_for_norm=False), "relabelled as the learner will see them", marks=TRAINS),
    pytest.param(course.check_cycle, _cycle_variant(targets_every_step=True), "ONCE per cycle", marks=TRAINS),
    pytest.param(course.check_cycle, _cycle_variant(targets=False), "did not move", marks=TRAINS),
    (course.check_strategy_sampler, _sampler_reward_from_ag_t, "NEXT achieved goal"),
    (course.check_strategy_sampler, _sampler_as_dict, "HERBatch"),
    (course.check_summary, lambda v: (float(np.mean(v)), *stats.bootstrap_ci(v)), "plain mean"),
    (course.check_summary, lambda v: (stats.iqm(v), *np.percentile(v, [2.5, 97.5])), "resampling the seeds"),
    (course.check_verdict, _verdict_by_iqm, "Overlapping intervals"),
])
def test_whole_piece_checks_name_the_mistake(check, answer, hint, capsys):
    check(answer)
    out = capsys.readouterr().out
    assert out.startswith("FAIL: ") and hint in out, out


@pytest.mark.parametrize("check, answer, correct", CASES)
def test_checks_accept_right_and_reject_wrong_answers(check, answer, correct, capsys):
    with np.errstate(all="ignore"):
        check(answer)
    out = capsys.readouterr().out.strip()
    assert out.startswith("PASS: " if correct else "FAIL: "), out
    assert "\n" not in out, "a check prints exactly one line"
    if not correct:
        with np.errstate(all="ignore"), pytest.raises(AssertionError):
            check(answer, raise_on_fail=True)


CHECKS = sorted({getattr(case, "values", case)[0] for case in CASES + WHOLE_PIECES}, key=lambda c: c.__name__)
SOLUTIONS = {"check_soft_update": "soft_update", "check_critic_targets": "critic_targets",
             "check_future_strategy": "future_steps", "check_reward_function": "reward",
             "check_normalize": "normalize", "check_clipped_targets": "clipped_targets", "check_her_batch": "her_batch",
             "check_ddpg_update": "ddpg_update", "check_relabel_batch": "relabel_batch", "check_goal_tensors": "goal_tensors",
             "check_cycle": "cycle", "check_strategy_sampler": "strategy_sampler", "check_summary": "summary",
             "check_verdict": "verdict", "check_predictions": "reach_ablation_predictions"}


@pytest.mark.parametrize("check", CHECKS, ids=lambda c: c.__name__)
def test_a_stub_is_not_attempted_not_a_crash(check, capsys):
    check(_not_written)
    out = capsys.readouterr().out.strip()
    assert out.startswith("NOT ATTEMPTED YET: _not_written still raises NotImplementedError (write me)"), out
    assert "\n" not in out
    with pytest.raises(AssertionError, match="NotImplementedError"):
        check(_not_written, raise_on_fail=True)


@pytest.mark.parametrize("check", CHECKS, ids=lambda c: c.__name__)
def test_the_reference_solutions_pass_and_grading_swaps_them_in(check, capsys, monkeypatch):
    from her_lab import course_solutions

    solution = getattr(course_solutions, SOLUTIONS[check.__name__])
    check(solution, raise_on_fail=True)
    assert capsys.readouterr().out.startswith("PASS: ")
    assert course.exercise(SOLUTIONS[check.__name__])(_not_written) is _not_written  # a learner's run
    monkeypatch.setenv(course.SOLUTIONS_ENV, "1")
    assert course.exercise(SOLUTIONS[check.__name__])(_not_written) is solution  # CI's grading run
    with pytest.raises(AssertionError):  # grading: nothing short of a PASS goes through
        check(_not_written)


def test_an_unknown_exercise_is_refused():
    with pytest.raises(ValueError, match="no exercise called 'soft_updat'"):
        course.exercise("soft_updat")


def test_normalize_without_eps_is_caught(capsys):
    with np.errstate(all="ignore"):
        course.check_normalize(lambda x, seen, eps, clip: np.clip((x - seen.mean(0)) / seen.std(0), -clip, clip))
    assert capsys.readouterr().out.startswith("FAIL: ")


@pytest.mark.parametrize("answer, hint", [
    (_relabel_reward_from_ag_t, "NEXT achieved goal"),
    (_relabel_reward_of_original_goal, "ORIGINAL goal"),
    (_relabel_from_the_past, "BEFORE the transition"),
    (_relabel_swapped_probability, "swapped"),
    (lambda b, n, k, fn, rng: sample_her_batch(b, n, "random", k, fn, rng), "OTHER episodes"),
])
def test_her_batch_check_names_the_mistake(answer, hint, capsys):
    course.check_her_batch(answer)
    out = capsys.readouterr().out
    assert out.startswith("FAIL: ") and hint in out, out


def test_soft_update_check_asks_for_no_grad(capsys):
    course.check_soft_update(_soft_update_without_no_grad)
    assert "@torch.no_grad()" in capsys.readouterr().out


def test_clipped_targets_check_names_the_mistake(capsys):
    course.check_clipped_targets(lambda r, q, g: r + g * q.clamp(-1 / (1 - g), 0))
    assert "clipped Q' instead of y" in capsys.readouterr().out
    course.check_clipped_targets(lambda r, q, g: (r + g * q).clamp(-50, 0))
    assert "must follow gamma" in capsys.readouterr().out


def test_find_asset_falls_back_to_the_checkout(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    missing = course.find_asset("assets/checkpoints/no-such-agent.pt")
    assert not missing.exists() and missing.is_relative_to(course.PACKAGE_ROOT)
    assert course.find_asset("her_lab/ddpg.py").exists()


# ----------------------------------------------------------------------------- committed notebooks
def test_there_are_notebooks():
    assert [p.name[:2] for p in NOTEBOOKS] == ["01", "02", "03", "04", "05", "06"]


def test_the_course_grades_twelve_exercises_and_two_predictions():
    """Rising difficulty across the course; predictions (written before an experiment runs) count apart."""
    names = []
    for path in NOTEBOOKS:
        for cell in json.loads(path.read_text())["cells"]:
            source = "".join(cell["source"])
            names += [line.split('"')[1] for line in source.splitlines() if line.startswith("@course.exercise(")]
    predictions = [n for n in names if n.endswith("_predictions")]
    assert len(names) - len(predictions) >= 12, names
    assert len(predictions) >= 2, names
    assert len(set(names)) == len(names), "each exercise is graded once"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_committed_small_with_outputs(path):
    assert path.stat().st_size < 1_000_000, f"{path.name} is over 1 MB: lower dpi or fewer frames"
    nb = json.loads(path.read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    for cell in code:
        source = "".join(cell["source"])
        assert not any(o["output_type"] == "error" for o in cell["outputs"]), f"committed error in: {source[:80]}"
        assert not any("application/vnd.jupyter.widget-view+json" in o.get("data", {}) for o in cell["outputs"]), \
            "no HTML widgets in the committed notebooks"
        if "# NBVAL_CHECK_OUTPUT" in source:
            assert cell["outputs"], f"a checked cell has no committed output: {source[:80]}"
    # exercises ship as stubs whose check says so; the solutions wait at the end
    exercises = [i for i, c in enumerate(nb["cells"]) if "@course.exercise(" in "".join(c["source"])]
    assert exercises, "every notebook has a graded exercise"
    for i in exercises:
        assert "raise NotImplementedError(" in "".join(nb["cells"][i]["source"])
        check = nb["cells"][i + 1]
        assert "course.check_" in "".join(check["source"])
        assert "".join(check["outputs"][0]["text"]).startswith("NOT ATTEMPTED YET: ")
    solutions = next(i for i, c in enumerate(nb["cells"]) if "".join(c["source"]).startswith("## Solutions"))
    assert solutions > max(exercises)
    assert not any("<details><summary>Solution" in "".join(c["source"]) for c in nb["cells"][:solutions])


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs_under_nbval(path):
    pytest.importorskip("nbval")
    env = {**os.environ, "HER_LAB_BUDGET": "ci", "MUJOCO_GL": "egl", "HER_LAB_SOLUTIONS": "1"}
    shipped_before = _changed_shipped_files()
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "--nbval-lax", "--nbval-current-env", "-p", "no:cacheprovider",
         str(path)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=900,
    )
    assert proc.returncode == 0, proc.stdout[-6000:] + proc.stderr[-2000:]
    # a learner's run writes under notebooks/runs/, never over what the project ships
    assert _changed_shipped_files() == shipped_before, f"{path.name} rewrote files that git tracks"


def _changed_shipped_files() -> str | None:
    """`git status` of the tracked files (None outside a git checkout, where there is nothing to compare)."""
    try:
        proc = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                              capture_output=True, text=True, timeout=60)
    except FileNotFoundError:
        return None
    return proc.stdout if proc.returncode == 0 else None


def _listings(nb_path: Path):
    """(cell index, qualified name, printed source) for each course.show_source listing in the
    notebook's stored outputs."""
    import re
    pattern = re.compile(r"her_lab code \(([\w.]+)\):\n((?:    .*\n|\n)*)")
    cells = json.loads(nb_path.read_text())["cells"]
    for i, cell in enumerate(cells):
        if cell["cell_type"] != "code":
            continue
        text = "".join("".join(o.get("text", "")) for o in cell.get("outputs", []) if o.get("output_type") == "stream")
        for match in pattern.finditer(text):
            yield i, match.group(1), match.group(2)


def _resolve(qualified: str):
    import importlib
    parts = qualified.split(".")
    for cut in range(len(parts) - 1, 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for name in parts[cut:]:
            obj = getattr(obj, name)
        return obj
    raise ImportError(qualified)


@pytest.mark.parametrize("nb_path", NOTEBOOKS, ids=lambda p: p.name)
def test_source_listings_show_the_code_as_it_is(nb_path):
    """A listing printed by course.show_source is stored output: it must be today's code, or the
    learner reads a function that no longer exists in that form."""
    import inspect
    import textwrap
    for i, name, printed in _listings(nb_path):
        now = textwrap.dedent(inspect.getsource(_resolve(name)))
        assert textwrap.dedent(printed).rstrip() == now.rstrip(), (
            f"{nb_path.name} cell {i} lists {name} as it was; execute the notebook again")
