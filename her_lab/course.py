"""Helpers for the course notebooks: exercise checks, source listings, shipped assets.

Every ``check_*`` function runs a learner's function and her_lab's on the same random
inputs and prints one line that starts with PASS or FAIL (with the first difference found
and, where it can tell, the likely mistake), or NOT ATTEMPTED YET while the exercise is
still the stub that raises NotImplementedError. It returns nothing, so a check cell shows
only that line. It catches the learner's exceptions and reports them as a FAIL, so a
notebook keeps running; tests pass ``raise_on_fail=True`` to turn a FAIL into an
AssertionError.

Grading (CI): with ``HER_LAB_SOLUTIONS=1`` in the environment, ``@course.exercise(name)``
replaces each learner's function by the reference answer in ``her_lab.course_solutions``
and every check raises unless it passes, so ``pytest --nbval-lax notebooks`` fails on any
check that the solutions do not pass.

Nothing here re-implements the algorithm: the reference answers are her_lab's own
functions (``soft_update``, ``critic_targets``, ``hindsight_goal_indices``,
``sample_her_batch``, ``Normalizer``, the env's ``compute_reward``).
"""

from __future__ import annotations

import copy
import functools
import inspect
import os
import textwrap
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from matplotlib.figure import Figure
from torch import nn

from her_lab.buffers import EpisodeBuffer
from her_lab.config import HERConfig
from her_lab.ddpg import DDPG, critic_targets, soft_update
from her_lab.goal_agent import GoalAgent
from her_lab.her import GoalStrategy, HERBatch, hindsight_goal_indices, relabel_probability, sample_her_batch
from her_lab.normalizer import Normalizer
from her_lab.train_her import Sampler

PACKAGE_ROOT = Path(__file__).resolve().parent.parent
"""The checkout her_lab was installed from (editable installs): where assets/ lives."""


# ----------------------------------------------------------------------------- assets
def find_asset(relpath: str | Path) -> Path:
    """``relpath`` (e.g. "assets/checkpoints/FetchPush-v4.pt") in the first place it exists.

    Looks in the current directory, its parent (a notebook runs in notebooks/) and the
    checkout her_lab was installed from. Returns the checkout's path when the file is
    nowhere, so ``find_asset(...).exists()`` is the guard a notebook needs.
    """
    relpath = Path(relpath)
    for base in (Path.cwd(), Path.cwd().parent, PACKAGE_ROOT):
        candidate = base / relpath
        if candidate.exists():
            return candidate
    return PACKAGE_ROOT / relpath


# ----------------------------------------------------------------------------- listings
def show_source(obj: Any, pseudocode: str | None = None) -> None:
    """Print the pseudocode line(s) an object implements, then its her_lab source."""
    if pseudocode:
        print("pseudocode:")
        print(textwrap.indent(textwrap.dedent(pseudocode).strip(), "    "))
        print()
    module = inspect.getmodule(obj)
    where = f"{module.__name__}.{obj.__qualname__}" if module else obj.__qualname__
    print(f"her_lab code ({where}):")
    print(textwrap.indent(textwrap.dedent(inspect.getsource(obj)), "    "))


# ----------------------------------------------------------------------------- exercises
SOLUTIONS_ENV = "HER_LAB_SOLUTIONS"
"""Set to 1 (CI does) to run the notebooks with the reference answers."""


def grading() -> bool:
    return os.environ.get(SOLUTIONS_ENV) == "1"


def exercise(name: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Mark a learner's function as the answer to exercise ``name``: it is returned as it is,
    except when grading (``HER_LAB_SOLUTIONS=1``), where the reference answer takes its place."""
    from her_lab import course_solutions

    if not hasattr(course_solutions, name):
        raise ValueError(f"no exercise called {name!r}")

    def mark(fn: Callable[..., Any]) -> Callable[..., Any]:
        return getattr(course_solutions, name) if grading() else fn

    return mark


def show_solution(name: str) -> None:
    """Print the reference answer to exercise ``name``."""
    from her_lab import course_solutions

    print(textwrap.dedent(inspect.getsource(getattr(course_solutions, name))))


class _NotAttempted(Exception):
    """The learner's function still raises NotImplementedError."""


def _graded(check: Callable[..., None]) -> Callable[..., None]:
    """A check that reports a stub as NOT ATTEMPTED YET, and raises on anything but a PASS
    when grading."""

    @functools.wraps(check)
    def run(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
        if grading():
            kwargs["raise_on_fail"] = True
        try:
            return check(fn, *args, **kwargs)
        except _NotAttempted as stub:
            message = (f"{_name(fn)} still raises NotImplementedError ({stub}). Write your answer in the "
                       "cell above, run it, then run this cell again.")
            print("NOT ATTEMPTED YET: " + message)
            if kwargs.get("raise_on_fail"):
                raise AssertionError(message) from None

    return run


# ----------------------------------------------------------------------------- reporting
def _report(ok: bool, message: str, raise_on_fail: bool) -> None:
    print(("PASS: " if ok else "FAIL: ") + message)
    if not ok and raise_on_fail:
        raise AssertionError(message)


def _name(fn: Callable[..., Any]) -> str:
    return getattr(fn, "__name__", repr(fn))


def _call(fn: Callable[..., Any], *args: Any) -> tuple[Any, str | None]:
    """fn(*args), or the exception it raised as text."""
    try:
        return fn(*args), None
    except NotImplementedError as stub:
        raise _NotAttempted(str(stub) or "the stub") from None
    except Exception as err:  # a learner's bug must not stop the notebook
        return None, f"{type(err).__name__}: {err}"


def _to_numpy(x: Any) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        return x.detach().cpu().numpy()
    return np.asarray(x)


# ----------------------------------------------------------------------------- DDPG
def _small_net(sizes: tuple[int, ...], seed: int) -> nn.Module:
    torch.manual_seed(seed)
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers[:-1])


@_graded
def check_soft_update(fn: Callable[[nn.Module, nn.Module, float], Any], raise_on_fail: bool = False) -> None:
    """Compare ``fn(target, source, tau)`` (in place, like her_lab's) with ``her_lab.soft_update``."""
    name = _name(fn)
    shapes = [(3, 8, 2), (5, 16, 16, 1), (4, 32, 4)]
    taus = [0.0, 0.005, 0.3, 1.0]
    for i, sizes in enumerate(shapes):
        source = _small_net(sizes, seed=10 + i)
        for tau in taus:
            start = _small_net(sizes, seed=100 + i)
            theirs, ours = copy.deepcopy(start), copy.deepcopy(start)
            src_before = copy.deepcopy(source)
            _, err = _call(fn, theirs, source, tau)  # (outside no_grad, as training calls it)
            if err and "leaf Variable that requires grad" in err:
                return _report(False, f"{name} changed parameters in place while autograd records: "
                               "decorate it with @torch.no_grad() (a target update is not part of any loss)",
                               raise_on_fail)
            if err:
                return _report(False, f"{name}(target, source, tau={tau}) raised {err}", raise_on_fail)
            soft_update(ours, source, tau)
            for (pname, p_src), p_before in zip(source.named_parameters(), src_before.parameters()):
                if not torch.equal(p_src, p_before):
                    return _report(False, f"{name} changed the SOURCE network ({pname}); only the target "
                                   "may move", raise_on_fail)
            for (pname, p_theirs), p_ours, p_start, p_src in zip(
                theirs.named_parameters(), ours.parameters(), start.parameters(), source.parameters()
            ):
                a, b = p_theirs.detach().numpy(), p_ours.detach().numpy()
                if np.allclose(a, b, atol=1e-6):
                    continue
                hint = ""
                if tau not in (0.0,) and np.allclose(a, p_start.detach().numpy()):
                    hint = " The target did not change: update its parameters in place (.copy_, .mul_, .lerp_)."
                elif np.allclose(a, (tau * p_start + (1 - tau) * p_src).detach().numpy(), atol=1e-6):
                    hint = " It looks like tau and 1 - tau are swapped: the SOURCE gets weight tau."
                diff = float(np.abs(a - b).max())
                return _report(False, f"with tau={tau}, parameter '{pname}' differs from her_lab.soft_update "
                               f"by up to {diff:.4g}.{hint}", raise_on_fail)
    return _report(True, f"{name} agrees with her_lab.soft_update ({len(shapes)} networks x taus {taus}).",
                   raise_on_fail)


@_graded
def check_critic_targets(fn: Callable[..., Any], raise_on_fail: bool = False) -> None:
    """Compare ``fn(rewards, next_q, gamma, terminated)`` with ``her_lab.critic_targets``."""
    name = _name(fn)
    g = torch.Generator().manual_seed(0)
    for trial, gamma in enumerate([0.99, 0.9, 0.5]):
        b = 64 + trial
        rewards = torch.randn(b, generator=g)
        next_q = 10 * torch.randn(b, generator=g)
        terminated = (torch.rand(b, generator=g) < 0.3).float()
        out, err = _call(fn, rewards.clone(), next_q.clone(), gamma, terminated.clone())
        if err:
            return _report(False, f"{name}(rewards, next_q, gamma, terminated) raised {err}", raise_on_fail)
        got = _to_numpy(out).astype(np.float64)
        want = critic_targets(rewards, next_q, gamma, terminated).numpy().astype(np.float64)
        if got.shape != want.shape:
            return _report(False, f"{name} returned shape {got.shape}, expected {want.shape} (one y_i per "
                           "transition)", raise_on_fail)
        if np.allclose(got, want, atol=1e-5):
            continue
        hint = ""
        if np.allclose(got, (rewards + gamma * next_q).numpy(), atol=1e-5):
            hint = " Terminal transitions must not bootstrap: multiply Q' by (1 - terminated)."
        elif np.allclose(got, (rewards + gamma * terminated * next_q).numpy(), atol=1e-5):
            hint = " The mask is inverted: bootstrap where terminated == 0, i.e. use (1 - terminated)."
        elif np.allclose(got, (rewards + next_q).numpy(), atol=1e-5):
            hint = " The discount gamma is missing."
        diff = float(np.abs(got - want).max())
        return _report(False, f"with gamma={gamma}, y differs from her_lab.critic_targets by up to "
                       f"{diff:.4g}.{hint}", raise_on_fail)
    return _report(True, f"{name} agrees with her_lab.critic_targets (3 random batches, with terminal states).",
                   raise_on_fail)


def _flat(net: nn.Module) -> torch.Tensor:
    return torch.cat([p.detach().reshape(-1) for p in net.parameters()]).double()


def _tiny_ddpg(seed: int) -> DDPG:
    """A small Pendulum-sized DDPG (3 inputs, 1 action in [-2, 2]) whose targets differ from
    the online networks, as they do after some training, and whose optimisers are plain SGD,
    so that a parameter's change is proportional to its gradient and a wrong loss shows."""
    from her_lab.networks import PaperActor, PaperCritic

    low, high = torch.tensor([-2.0]), torch.tensor([2.0])

    def nets(s: int) -> tuple[nn.Module, nn.Module]:
        torch.manual_seed(s)
        return PaperActor(3, low, high, (32, 24), final_init=0.3), PaperCritic(3, 1, (32, 24), final_init=0.3)

    actor, critic = nets(seed)
    ddpg = DDPG(actor, critic, actor_lr=1e-3, critic_lr=1e-3, gamma=0.9)
    actor_target, critic_target = nets(seed + 1)
    ddpg.actor_target.load_state_dict(actor_target.state_dict())
    ddpg.critic_target.load_state_dict(critic_target.state_dict())
    ddpg.actor_opt = torch.optim.SGD(ddpg.actor.parameters(), lr=0.05)
    ddpg.critic_opt = torch.optim.SGD(ddpg.critic.parameters(), lr=0.05)
    return ddpg


def _pendulum_batch(g: torch.Generator, b: int = 64) -> dict[str, torch.Tensor]:
    def states() -> torch.Tensor:
        angle = (2 * torch.rand(b, generator=g) - 1) * torch.pi
        return torch.stack([angle.cos(), angle.sin(), 8 * (2 * torch.rand(b, generator=g) - 1)], dim=1)

    return {"obs": states(), "act": 4 * torch.rand(b, 1, generator=g) - 2, "reward": -16 * torch.rand(b, generator=g),
            "next_obs": states(), "terminated": (torch.rand(b, generator=g) < 0.25).float()}


def _scale_of(change: torch.Tensor, reference: torch.Tensor) -> float | None:
    """c if change = c * reference (both parameter changes), else None."""
    norm = float(reference.norm())
    if norm == 0:
        return None
    c = float(change @ reference) / norm ** 2
    return c if float((change - c * reference).norm()) <= 1e-3 * max(norm, float(change.norm())) else None


def _ddpg_variant(before: DDPG, batch: dict[str, torch.Tensor], online_targets: bool = False,
                  frozen_critic: bool = False, gamma: float | None = None, no_mask: bool = False) -> DDPG:
    """her_lab's DDPG.update from ``before`` on altered inputs: what a typical mistake computes."""
    alt = copy.deepcopy(before)
    if online_targets:
        alt.critic_target.load_state_dict(alt.critic.state_dict())
        alt.actor_target.load_state_dict(alt.actor.state_dict())
    if frozen_critic:
        for group in alt.critic_opt.param_groups:
            group["lr"] = 0.0
    alt.gamma = alt.gamma if gamma is None else gamma
    alt.update({k: v for k, v in batch.items() if k != "terminated" or not no_mask})
    return alt


@_graded
def check_ddpg_update(fn: Callable[..., Any], raise_on_fail: bool = False) -> None:
    """Compare ``fn(actor, critic, actor_target, critic_target, actor_opt, critic_opt, batch, gamma)``,
    lines 12-14 of Figure 1.1, with ``her_lab.DDPG.update`` on the same networks and batches.

    Three updates in a row on random Pendulum-like batches (some transitions terminal); the
    optimisers are plain SGD, so every wrong gradient shows in the weights. On a mismatch
    her_lab's update is run again on altered inputs (targets equal to the online networks,
    gamma = 1, no terminal flags, a frozen critic) to name the likely mistake.
    """
    name = _name(fn)
    g = torch.Generator().manual_seed(0)
    theirs, ours = _tiny_ddpg(0), _tiny_ddpg(0)
    for update in range(1, 4):
        batch = _pendulum_batch(g)
        before = copy.deepcopy(ours)
        _, err = _call(fn, theirs.actor, theirs.critic, theirs.actor_target, theirs.critic_target, theirs.actor_opt,
                       theirs.critic_opt, {k: v.clone() for k, v in batch.items()}, theirs.gamma)
        if err:
            return _report(False, f"{name}(actor, critic, actor_target, critic_target, actor_opt, critic_opt, batch, "
                           f"gamma) raised {err}", raise_on_fail)
        ours.update(batch)
        where = f"after update {update}"
        for net in ("actor_target", "critic_target"):
            if not torch.equal(_flat(getattr(theirs, net)), _flat(getattr(before, net))):
                return _report(False, f"{where}, {net} changed: lines 12-14 leave the targets alone (they move only "
                               "in line 15, the soft update, which training calls separately)", raise_on_fail)

        variant = functools.partial(_ddpg_variant, before, batch)
        start_q, got_q, want_q = _flat(before.critic), _flat(theirs.critic), _flat(ours.critic)
        if not torch.allclose(got_q, want_q, atol=1e-5):
            scale = _scale_of(got_q - start_q, want_q - start_q)
            hint = " The loss is L = 1/N sum_i (y_i - Q(s_i, a_i))^2 with y computed without gradient; then " \
                "critic_opt.zero_grad(), L.backward(), critic_opt.step(). (If critic_opt.step() runs after the actor's " \
                "backward too, the actor loss moves the critic.)"
            if torch.equal(got_q, start_q):
                hint = " The critic did not move: critic_opt.zero_grad(), loss.backward(), critic_opt.step()."
            elif torch.allclose(got_q, _flat(variant(online_targets=True).critic), atol=1e-5):
                hint = (" y was computed with the online networks: use the TARGET networks, "
                        "critic_target(next_obs, actor_target(next_obs)).")
            elif torch.allclose(got_q, _flat(variant(gamma=1.0).critic), atol=1e-5):
                hint = " The discount gamma is missing from y."
            elif torch.allclose(got_q, _flat(variant(no_mask=True).critic), atol=1e-5):
                hint = " Terminal transitions bootstrap: multiply Q' by (1 - batch['terminated'])."
            elif scale is not None and abs(scale - len(batch["reward"])) < 0.01 * len(batch["reward"]):
                hint = " The step is N times too large: average the squared errors (mean), do not sum them."
            elif scale is not None and abs(scale + 1) < 0.01:
                hint = " The critic moved the wrong way: minimise (y - Q)^2, do not maximise it."
            elif update > 1:
                hint = (" The first update agreed: are the gradients reset before each backward "
                        "(critic_opt.zero_grad())?" + hint)
            diff = float((got_q - want_q).abs().max())
            return _report(False, f"{where}, the critic differs from her_lab's DDPG.update by up to {diff:.3g}.{hint}",
                           raise_on_fail)
        start_mu, got_mu, want_mu = _flat(before.actor), _flat(theirs.actor), _flat(ours.actor)
        if not torch.allclose(got_mu, want_mu, atol=1e-5):
            scale = _scale_of(got_mu - start_mu, want_mu - start_mu)
            hint = " The actor's loss is -1/N sum_i Q(s_i, mu(s_i)) on the UPDATED critic, then actor_opt.step()."
            if torch.equal(got_mu, start_mu):
                hint = (" The actor did not move: its loss must reach it through mu(s), -critic(obs, actor(obs)).mean() "
                        "(not the buffer's actions), then actor_opt.zero_grad(), backward(), actor_opt.step().")
            elif scale is not None and abs(scale + 1) < 0.01:
                hint = " The actor moved the wrong way: minimise -Q(s, mu(s)) (gradient ASCENT on Q)."
            elif torch.allclose(got_mu, _flat(variant(frozen_critic=True).actor), atol=1e-5):
                hint = " The actor step used the critic from before its update: update the critic first, then the actor."
            elif update > 1:
                hint = " The first update agreed: are the gradients reset before each backward (actor_opt.zero_grad())?"
            diff = float((got_mu - want_mu).abs().max())
            return _report(False, f"{where}, the actor differs from her_lab's DDPG.update by up to {diff:.3g}.{hint}",
                           raise_on_fail)
    return _report(True, f"{name} agrees with her_lab's DDPG.update: critic and actor after 3 updates (terminal "
                   "transitions included, targets untouched).", raise_on_fail)


@_graded
def check_clipped_targets(fn: Callable[[torch.Tensor, torch.Tensor, float], Any],
                          raise_on_fail: bool = False) -> None:
    """Compare ``fn(rewards, next_q, gamma)`` with ``her_lab.critic_targets`` clipped to
    [-1/(1-gamma), 0], the targets of DDPG + HER on a -1/0 reward (nothing is terminal).

    The inputs are torch tensors of shape (B,): rewards in {-1, 0}, and next_q spread
    well outside the possible range, as an untrained target critic's values are.
    """
    name = _name(fn)
    g = torch.Generator().manual_seed(0)
    for trial, gamma in enumerate([0.98, 0.9, 0.5]):
        b = 200 + trial
        low = -1.0 / (1.0 - gamma)
        rewards = -(torch.rand(b, generator=g) < 0.7).float()
        next_q = low * (1.6 * torch.rand(b, generator=g) - 0.3)  # from 0.3 |low| above 0 to 1.3 |low| below low
        out, err = _call(fn, rewards.clone(), next_q.clone(), gamma)
        if err:
            return _report(False, f"{name}(rewards, next_q, gamma) raised {err}", raise_on_fail)
        got = _to_numpy(out).astype(np.float64)
        want = critic_targets(rewards, next_q, gamma, clip=(low, 0.0)).numpy().astype(np.float64)
        if got.shape != want.shape:
            return _report(False, f"{name} returned shape {got.shape}, expected {want.shape} (one y_i per "
                           "transition)", raise_on_fail)
        if np.allclose(got, want, atol=1e-5):
            continue
        r, q = rewards.numpy().astype(np.float64), next_q.numpy().astype(np.float64)
        y = r + gamma * q
        hint = ""
        if np.allclose(got, y, atol=1e-5):
            hint = " The targets are not clipped at all."
        elif np.allclose(got, r + gamma * np.clip(q, low, 0.0), atol=1e-5):
            hint = (" You clipped Q' instead of y. That keeps every target in range too (y then lies in "
                    "[r - gamma/(1-gamma), r]), but it is not this exercise's convention: clip the whole target "
                    "y = r + gamma * Q' to [-1/(1-gamma), 0], as her_lab and the reference implementations do.")
        elif np.allclose(got, np.clip(y, -50.0, 0.0), atol=1e-5):
            hint = " The lower bound must follow gamma: -1/(1-gamma), not the -50 of gamma = 0.98."
        elif np.allclose(got, np.minimum(y, 0.0), atol=1e-5):
            hint = f" Only the upper bound 0 is applied; clip from below at -1/(1-gamma) = {low:.4g} too."
        elif np.allclose(got, np.maximum(y, low), atol=1e-5):
            hint = " Only the lower bound is applied; no return of a -1/0 reward is above 0."
        elif np.allclose(got, np.clip(y, -1.0 / gamma, 0.0), atol=1e-5):
            hint = " The lower bound is -1/(1-gamma), the return of a reward of -1 at every step forever."
        diff = float(np.abs(got - want).max())
        return _report(False, f"with gamma={gamma}, y differs from her_lab.critic_targets(..., clip=(-1/(1-gamma), "
                       f"0)) by up to {diff:.4g}.{hint}", raise_on_fail)
    return _report(True, f"{name} agrees with her_lab.critic_targets clipped to [-1/(1-gamma), 0] "
                   "(gamma 0.98, 0.9, 0.5; targets outside the range on both sides).", raise_on_fail)


# ----------------------------------------------------------------------------- HER
@_graded
def check_future_strategy(fn: Callable[[np.ndarray, int, np.random.Generator], Any],
                          raise_on_fail: bool = False) -> None:
    """Check ``fn(t, horizon, rng) -> j``, the step of each transition's ``future`` goal.

    A sampler cannot be compared number for number (two correct ones may draw their
    random numbers differently), so this checks what must hold: j in [t+1, T] for every
    transition, j = T for the last one, and, per t, the same distribution of j as her_lab's
    ``hindsight_goal_indices("future", ...)`` (each step in [t+1, T] equally likely).
    """
    name = _name(fn)
    T = 50
    rng = np.random.default_rng(0)
    t = rng.integers(0, T, size=20_000)
    out, err = _call(fn, t.copy(), T, np.random.default_rng(1))
    if err:
        return _report(False, f"{name}(t, horizon, rng) raised {err}", raise_on_fail)
    j = _to_numpy(out)
    if j.shape != t.shape:
        return _report(False, f"{name} returned shape {j.shape} for t of shape {t.shape}: one goal step per "
                       "transition", raise_on_fail)
    if not np.allclose(j, np.round(j)):
        return _report(False, f"{name} returned non-integer steps (e.g. {j[0]}); goal steps index ag_0..ag_T",
                       raise_on_fail)
    j = np.round(j).astype(np.int64)
    if (j < t).any():
        return _report(False, "some goals come from before the transition (j < t): that is the 'episode' "
                       "strategy, not 'future'.", raise_on_fail)
    if (j == t).any():
        return _report(False, "some goals come from step t itself: future goals are the achieved goals AFTER "
                       "the transition, j in [t+1, T] (ag_t is what s_t had already reached).", raise_on_fail)
    if (j > T).any():
        return _report(False, f"some goal steps are past the end of the episode (j > T = {T}).", raise_on_fail)
    last, err = _call(fn, np.full(500, T - 1), T, np.random.default_rng(2))
    if err:
        return _report(False, f"{name} raised {err} for the last transition t = T-1", raise_on_fail)
    if not (np.round(_to_numpy(last)) == T).all():
        return _report(False, f"for the last transition t = T-1 = {T - 1} the only future goal is ag_T "
                       f"(j = {T}).", raise_on_fail)
    for t0 in (0, 10, 35):
        n = 40_000
        theirs, err = _call(fn, np.full(n, t0), T, np.random.default_rng(3 + t0))
        if err:
            return _report(False, f"{name} raised {err}", raise_on_fail)
        theirs = np.round(_to_numpy(theirs)).astype(np.int64)
        _, ours = hindsight_goal_indices(GoalStrategy.FUTURE, np.zeros(n, dtype=np.int64), np.full(n, t0), T, 1,
                                         np.random.default_rng(4 + t0))
        f_theirs = np.bincount(theirs, minlength=T + 1) / n
        f_ours = np.bincount(ours, minlength=T + 1) / n
        if not np.allclose(f_theirs, f_ours, atol=0.01):
            hint = ""
            if f_theirs[T] == 0:
                hint = f" Step T = {T} never appears: ag_T, the final achieved goal, is a future goal too."
            elif f_theirs[t0 + 1] == 0:
                hint = f" Step t+1 = {t0 + 1} never appears: the very next achieved goal counts."
            worst = int(np.abs(f_theirs - f_ours).argmax())
            return _report(False, f"for t={t0} the goal steps are not uniform on [t+1, T]: step {worst} is drawn "
                           f"{f_theirs[worst]:.3f} of the time, her_lab draws it {f_ours[worst]:.3f}.{hint}",
                           raise_on_fail)
    return _report(True, f"{name} samples j uniformly from [t+1, T], like her_lab's 'future' strategy.",
                   raise_on_fail)


@_graded
def check_reward_function(fn: Callable[[np.ndarray, np.ndarray], Any], env_id: str = "FetchPush-v4",
                          raise_on_fail: bool = False) -> None:
    """Compare ``fn(achieved_goal, desired_goal)`` (batched, (B, 3)) with the env's compute_reward."""
    from her_lab.envs import make_env, reward_function

    name = _name(fn)
    env = make_env(env_id)
    compute_reward = reward_function(env)
    threshold = float(env.unwrapped.distance_threshold)
    env.close()
    rng = np.random.default_rng(0)
    b = 1000
    achieved = rng.uniform([1.0, 0.4, 0.4], [1.6, 1.1, 0.9], size=(b, 3))
    # distances spread on both sides of the threshold, including exactly-zero ones
    direction = rng.standard_normal((b, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    dist = rng.uniform(0.0, 3 * threshold, size=b)
    dist[:20] = 0.0
    desired = achieved + dist[:, None] * direction
    out, err = _call(fn, achieved.copy(), desired.copy())
    if err:
        return _report(False, f"{name}(achieved_goal, desired_goal) raised {err}", raise_on_fail)
    got = _to_numpy(out).astype(np.float64)
    want = np.asarray(compute_reward(achieved, desired, None), dtype=np.float64)
    if got.shape != want.shape:
        return _report(False, f"{name} returned shape {got.shape} for {b} goals, expected {want.shape}: one reward "
                       "per row (reduce over the last axis only)", raise_on_fail)
    if np.allclose(got, want):
        return _report(True, f"{name} agrees with {env_id}'s compute_reward on {b} goal pairs.", raise_on_fail)
    hint = ""
    if np.allclose(got, -want - 1):
        hint = " The two cases are swapped: 0 when within the threshold, -1 otherwise."
    elif np.allclose(got, want + 1) or np.allclose(got, -want):
        hint = " The values should be -1 (not reached) and 0 (reached)."
    elif set(np.unique(got)) <= {-1.0, 0.0}:
        hint = f" Check the threshold ({threshold}, env.unwrapped.distance_threshold) and the Euclidean norm."
    wrong = int((~np.isclose(got, want)).sum())
    return _report(False, f"{name} disagrees with compute_reward on {wrong} of {b} goal pairs.{hint}",
                   raise_on_fail)


def _random_walk_buffer(rng: np.random.Generator, n: int = 24, T: int = 50) -> EpisodeBuffer:
    """A buffer of n synthetic Fetch-like episodes whose achieved goal moves about 5 cm a
    step (so r(ag_t, g) and r(ag_{t+1}, g) often differ) and whose observation starts
    with the achieved goal. Every stored number is distinct, so a goal can be traced
    back to the step it was copied from."""
    start = rng.uniform([1.1, 0.5, 0.42], [1.5, 1.0, 0.45], size=(n, 1, 3))
    ag = start + np.cumsum(rng.normal(0.0, 0.03, size=(n, T + 1, 3)), axis=1)
    ag[:, 0] = start[:, 0]
    g = np.repeat(rng.uniform([1.1, 0.5, 0.42], [1.5, 1.0, 0.8], size=(n, 1, 3)), T, axis=1)
    obs = np.concatenate([ag, rng.standard_normal((n, T + 1, 3))], axis=-1)
    buffer = EpisodeBuffer(obs_dim=6, goal_dim=3, act_dim=4, horizon=T, capacity_transitions=n * T)
    buffer.store({"obs": obs, "ag": ag, "g": g, "act": rng.uniform(-1, 1, size=(n, T, 4))})
    return buffer


def _field(batch: Any, key: str) -> np.ndarray | None:
    value = batch.get(key) if isinstance(batch, dict) else getattr(batch, key, None)
    return None if value is None else _to_numpy(value)


def _fetch_reward(env_id: str) -> Any:
    """The env's own compute_reward (batched), from a throwaway env."""
    from her_lab.envs import make_env, reward_function

    env = make_env(env_id)
    reward_fn = reward_function(env)
    env.close()
    return reward_fn


class _Sampled:
    """A learner's minibatch, checked against the buffer it was drawn from: where each
    sample's goal came from (``src_ep``, ``src_step``: -1 where it is no stored achieved
    goal) and whether it is the original goal."""

    KEYS = ("obs", "goal", "next_obs", "reward", "episode", "t")

    def __init__(self, batch: Any, buffer: EpisodeBuffer, b: int, who: str):
        self.buffer, self.b, self.who = buffer, b, who
        self.fields = {key: _field(batch, key) for key in self.KEYS}

    def problem(self) -> str | None:
        """What is wrong with the batch's layout or its transitions, or None."""
        buffer, b, T = self.buffer, self.b, self.buffer.horizon
        missing = [key for key, value in self.fields.items() if value is None]
        if missing:
            return (f"{self.who} returned a batch without {missing}: return a HERBatch (or a dict) with obs, goal, "
                    "next_obs, reward, episode and t")
        self.ep, self.t = self.fields["episode"].astype(np.int64), self.fields["t"].astype(np.int64)
        self.goal = self.fields["goal"]
        self.reward = self.fields["reward"].astype(np.float64).reshape(-1)
        if self.ep.shape != (b,) or self.t.shape != (b,) or self.goal.shape != (b, 3) or self.reward.shape != (b,):
            return (f"{self.who} returned episode {self.ep.shape}, t {self.t.shape}, goal {self.goal.shape}, reward "
                    f"{self.reward.shape} for batch_size={b}; expected ({b},), ({b},), ({b}, 3), ({b},)")
        if ((self.ep < 0) | (self.ep >= buffer.n_episodes)).any():
            return f"some episode indices are outside [0, {buffer.n_episodes - 1}]"
        if ((self.t < 0) | (self.t >= T)).any():
            return (f"some transition indices t are outside [0, T-1] = [0, {T - 1}]; t = T is the final state, which "
                    "starts no transition")
        ep, t = self.ep, self.t
        if not np.allclose(self.fields["obs"], buffer.obs[ep, t]):
            return "obs is not s_t of the sampled (episode, t): take buffer.obs[episode, t]"
        if not np.allclose(self.fields["next_obs"], buffer.obs[ep, t + 1]):
            return "next_obs is not s_{t+1} of the sampled (episode, t): take buffer.obs[episode, t + 1]"
        self.original = np.all(self.goal == buffer.g[ep, t], axis=-1)
        # every stored number is distinct: an exact match names the achieved goal a goal was copied from
        flat = buffer.ag[:buffer.n_episodes].reshape(-1, 3)
        index = {row.tobytes(): i for i, row in enumerate(flat)}
        where = np.array([index.get(row.tobytes(), -1) for row in self.goal.astype(flat.dtype)], dtype=np.int64)
        self.src_ep = np.where(where >= 0, where // (T + 1), -1)
        self.src_step = np.where(where >= 0, where % (T + 1), -1)
        self.relabelled = ~self.original
        return None

    def reward_problem(self, reward_fn: Any) -> str | None:
        """Rewards that are not compute_reward(ag_{t+1}, goal), with the likely reason."""
        buffer, ep, t, goal, reward = self.buffer, self.ep, self.t, self.goal, self.reward
        want = np.asarray(reward_fn(buffer.ag[ep, t + 1], goal, None), dtype=np.float64)
        wrong = ~np.isclose(reward, want)
        if not wrong.any():
            return None
        hint = ""
        if np.allclose(reward, np.asarray(reward_fn(buffer.ag[ep, t], goal, None))):
            hint = (" They are r(ag_t, g'): the reward of transition t is read off the NEXT achieved goal ag_{t+1}, "
                    "the state its action produced.")
        elif np.allclose(reward, np.asarray(reward_fn(buffer.ag[ep, t + 1], buffer.g[ep, t], None))):
            hint = " They are the rewards of the ORIGINAL goal: recompute them after relabelling, with the new goal."
        elif np.allclose(reward, -want - 1):
            hint = " 0 and -1 are swapped."
        return f"{int(wrong.sum())} of {self.b} rewards differ from compute_reward(ag_{{t+1}}, goal).{hint}"

    def shares(self) -> dict[str, float]:
        """The statistics two correct samplers of one strategy share (up to sampling noise)."""
        T, rel = self.buffer.horizon, self.relabelled
        own = rel & (self.src_ep == self.ep)
        return {
            "the share of relabelled goals": float(rel.mean()),
            "the share of goals from the same episode": float(own.mean()),
            "the share with j = T": float((own & (self.src_step == T)).mean()),
            "the share with j <= t": float((own & (self.src_step <= self.t)).mean()),
            "the share with j = t+1": float((own & (self.src_step == self.t + 1)).mean()),
            "the share of reward 0": float((self.reward == 0).mean()),
        }


def _shares_of(batch: HERBatch, buffer: EpisodeBuffer) -> dict[str, float]:
    sampled = _Sampled(batch, buffer, len(batch.t), "sample_her_batch")
    assert sampled.problem() is None
    return sampled.shares()


@_graded
def check_her_batch(fn: Callable[..., Any], env_id: str = "FetchPush-v4", raise_on_fail: bool = False) -> None:
    """Check ``fn(buffer, batch_size, k, reward_fn, rng)``, a ``future`` relabelling sampler
    that returns a batch like ``her_lab.sample_her_batch(buffer, batch_size, "future", k,
    reward_fn, rng)`` (a HERBatch, or a dict with the same names).

    It runs on an EpisodeBuffer of synthetic episodes and checks, per sample, what must
    hold: s_t and s_{t+1} belong together, each goal is the original one or an achieved
    goal ag_j of the same episode with j in [t+1, T], and the reward is the env's
    compute_reward(ag_{t+1}, goal). Then the shares (relabelled, j = t+1, reward 0) are
    compared with her_lab's ``sample_her_batch`` on the same buffer.
    """
    name = _name(fn)
    reward_fn = _fetch_reward(env_id)
    buffer = _random_walk_buffer(np.random.default_rng(0))
    T, b, k = buffer.horizon, 20_000, 4
    batch, err = _call(fn, buffer, b, k, reward_fn, np.random.default_rng(1))
    if err:
        return _report(False, f"{name}(buffer, batch_size, k, reward_fn, rng) raised {err}", raise_on_fail)
    s = _Sampled(batch, buffer, b, name)
    problem = s.problem()
    if problem:
        return _report(False, problem, raise_on_fail)
    t, j, relabelled = s.t, s.src_step, s.relabelled
    stray = relabelled & (s.src_ep != s.ep)
    if stray.any():
        hint = (" They are achieved goals of OTHER episodes: that is the 'random' strategy; 'future' takes them from "
                "the transition's own episode." if (s.src_ep[stray] >= 0).all() else
                " A goal must be copied from buffer.ag[episode, j] (or be the original buffer.g[episode, t]).")
        return _report(False, f"{int(stray.sum())} of {b} goals are neither the original goal nor an achieved goal of "
                       f"the same episode.{hint}", raise_on_fail)
    if (relabelled & (j < t)).any():
        return _report(False, "some hindsight goals come from BEFORE the transition (j < t): 'future' goals are the "
                       "achieved goals after it, j in [t+1, T].", raise_on_fail)
    if (relabelled & (j == t)).any():
        return _report(False, "some hindsight goals are ag_t, where s_t already was: future goals are ag_j with j in "
                       "[t+1, T], the places the action a_t and its successors led to.", raise_on_fail)
    share, expected = float(relabelled.mean()), relabel_probability("future", k)
    if abs(share - expected) > 0.02:
        hint = " The probabilities look swapped: KEEP the original goal with 1/(1+k)." \
            if abs(share - 1.0 / (1.0 + k)) < 0.02 else ""
        return _report(False, f"{share:.3f} of the goals are relabelled, expected 1 - 1/(1+k) = {expected:.3f} for "
                       f"k={k}.{hint}", raise_on_fail)
    problem = s.reward_problem(reward_fn)
    if problem:
        return _report(False, problem, raise_on_fail)
    ref = sample_her_batch(buffer, b, GoalStrategy.FUTURE, k, reward_fn, np.random.default_rng(2))
    ref_u = ((ref.goal_step - ref.t - 1) / (T - ref.t))[ref.relabelled]
    u = ((j - t - 1) / (T - t))[relabelled]
    theirs, ours = s.shares(), _shares_of(ref, buffer)
    for label, tol in (("the share with j = t+1", 0.01), ("the share with j = T", 0.01), ("the share of reward 0", 0.02)):
        if abs(theirs[label] - ours[label]) > tol:
            return _report(False, f"{label} is {theirs[label]:.3f}; her_lab.sample_her_batch('future') gives "
                           f"{ours[label]:.3f}: draw j uniformly from [t+1, T] for every transition.", raise_on_fail)
    if abs(float(u.mean()) - float(ref_u.mean())) > 0.02:
        return _report(False, f"the mean of (j - t - 1) / (T - t) is {u.mean():.3f}; her_lab.sample_her_batch('future') "
                       f"gives {ref_u.mean():.3f}: draw j uniformly from [t+1, T] for every transition.", raise_on_fail)
    return _report(True, f"{name} relabels like her_lab.sample_her_batch('future'): goals from [t+1, T] of the same "
                   f"episode, {share:.2f} relabelled, rewards r(ag_{{t+1}}, g') ({b} samples).", raise_on_fail)


_WHERE_GOALS_COME_FROM = {
    "final": "ag_T of the transition's own episode",
    "future": "ag_j of the same episode, j uniform in [t+1, T]",
    "episode": "ag_j of the same episode, j uniform in [0, T]",
    "random": "ag_j of a uniformly drawn stored episode, j uniform in [0, T]",
    "none": "nowhere: every sample keeps its original goal",
}


@_graded
def check_relabel_batch(fn: Callable[..., Any], env_id: str = "FetchReach-v4", raise_on_fail: bool = False) -> None:
    """Check ``fn(buffer, batch_size, strategy, k, reward_fn, rng)``, a relabelling sampler for
    every strategy (final, future, episode, random, none), against
    ``her_lab.sample_her_batch`` with the same arguments.

    Per sample it checks what must hold (s_t and s_{t+1} of one transition, each goal the
    original or a stored achieved goal, rewards compute_reward(ag_{t+1}, goal)); per strategy
    it compares the shares that any correct sampler reproduces: relabelled, from the same
    episode, j = T, j <= t, j = t+1, reward 0.
    """
    name = _name(fn)
    reward_fn = _fetch_reward(env_id)
    buffer = _random_walk_buffer(np.random.default_rng(0))
    b = 20_000
    for trial, (strategy, k) in enumerate([("future", 4), ("final", 4), ("episode", 2), ("random", 4), ("none", 4),
                                           ("future", 1)]):
        call = f"{name}(buffer, {b}, {strategy!r}, k={k}, reward_fn, rng)"
        batch, err = _call(fn, buffer, b, strategy, k, reward_fn, np.random.default_rng(10 + trial))
        if err:
            return _report(False, f"{call} raised {err}", raise_on_fail)
        s = _Sampled(batch, buffer, b, call)
        problem = s.problem() or s.reward_problem(reward_fn)
        if problem:
            return _report(False, f"strategy {strategy!r}: {problem}", raise_on_fail)
        if (s.relabelled & (s.src_ep < 0)).any():
            return _report(False, f"strategy {strategy!r}: some goals are neither the original goal buffer.g[episode, t] "
                           "nor a stored achieved goal buffer.ag[e, j]", raise_on_fail)
        ref = sample_her_batch(buffer, b, strategy, k, reward_fn, np.random.default_rng(100 + trial))
        theirs, ours = s.shares(), _shares_of(ref, buffer)
        for label in theirs:
            if abs(theirs[label] - ours[label]) <= 0.02:
                continue
            hint = f" For {strategy!r} the goals are {_WHERE_GOALS_COME_FROM[strategy]}"
            if label == "the share of relabelled goals":
                hint += f", a share 1 - 1/(1+k) = {relabel_probability(strategy, k):.3f} of the samples"
                if strategy == "none":
                    hint = " Strategy 'none' never relabels (k does not matter)"
                elif abs(theirs[label] - 1.0 / (1.0 + k)) < 0.02:
                    hint += " (yours look swapped: KEEP the original goal with probability 1/(1+k))"
            return _report(False, f"strategy {strategy!r}, k={k}: {label} is {theirs[label]:.3f}; "
                           f"her_lab.sample_her_batch gives {ours[label]:.3f}.{hint}.", raise_on_fail)
    return _report(True, f"{name} relabels like her_lab.sample_her_batch for final, future, episode, random and none "
                   f"(shares within 0.02 over {b} samples each; rewards r(ag_{{t+1}}, g')).", raise_on_fail)


@_graded
def check_strategy_sampler(fn: Callable[[EpisodeBuffer, int, np.random.Generator], Any], env_id: str = "FetchReach-v4",
                           raise_on_fail: bool = False) -> None:
    """Check ``fn(buffer, batch_size, rng) -> HERBatch``, a sampler of one's own design that
    ``train_her(..., sampler=fn)`` can train with: the goals are the designer's choice, but
    every sample must be a real transition (s_t, a_t, s_{t+1}) and its reward
    compute_reward(ag_{t+1}, goal). The PASS line describes where the goals come from."""
    name = _name(fn)
    reward_fn = _fetch_reward(env_id)
    buffer = _random_walk_buffer(np.random.default_rng(0))
    b = 5_000
    batch, err = _call(fn, buffer, b, np.random.default_rng(1))
    if err:
        return _report(False, f"{name}(buffer, batch_size, rng) raised {err}", raise_on_fail)
    if not isinstance(batch, HERBatch):
        return _report(False, f"{name} returned a {type(batch).__name__}: return a her_lab.her.HERBatch, the type "
                       "train_her's updates read (build one with HERBatch(obs=..., act=..., ...))", raise_on_fail)
    s = _Sampled(batch, buffer, b, name)
    problem = s.problem() or s.reward_problem(reward_fn)
    if problem:
        return _report(False, problem, raise_on_fail)
    ep, t = s.ep, s.t
    if not np.allclose(_to_numpy(batch.act), buffer.act[ep, t]):
        return _report(False, "act is not a_t of the sampled (episode, t): take buffer.act[episode, t]", raise_on_fail)
    if not np.allclose(_to_numpy(batch.next_ag), buffer.ag[ep, t + 1]):
        return _report(False, "next_ag is not ag_{t+1} of the sampled (episode, t): take buffer.ag[episode, t + 1]",
                       raise_on_fail)
    if not np.isfinite(s.goal).all():
        return _report(False, "some goals are NaN or inf", raise_on_fail)
    if not s.relabelled.any():
        return _report(False, "no goal is relabelled: that is the strategy 'none', no hindsight at all", raise_on_fail)
    shares = s.shares()
    own = s.relabelled & (s.src_ep == ep)
    later = float((own & (s.src_step > t)).mean())
    other = float((s.relabelled & (s.src_ep >= 0) & (s.src_ep != ep)).mean())
    new = float((s.relabelled & (s.src_ep < 0)).mean())
    return _report(True, f"{name} returns valid minibatches: {shares['the share of relabelled goals']:.2f} relabelled "
                   f"({later:.2f} from later in the same episode, {other:.2f} from other episodes, {new:.2f} not a "
                   f"stored achieved goal), reward 0 in {shares['the share of reward 0']:.2f} ({b} samples).",
                   raise_on_fail)


@_graded
def check_normalize(fn: Callable[[np.ndarray, np.ndarray, float, float], Any], raise_on_fail: bool = False) -> None:
    """Compare ``fn(x, seen, eps, clip)`` with ``her_lab.Normalizer`` fed with ``seen``.

    ``seen`` (N, dim) are the samples observed so far; the answer is
    clip((x - mean) / max(std, eps), -clip, clip) with the mean and std of ``seen``.
    """
    name = _name(fn)
    rng = np.random.default_rng(0)
    for trial, (eps, clip) in enumerate([(0.01, 5.0), (1e-3, 2.0)]):
        dim = 6 + trial
        scale = rng.uniform(0.01, 10.0, size=dim)
        seen = rng.normal(rng.uniform(-5, 5, size=dim), scale, size=(500, dim))
        x = rng.normal(seen.mean(0), 3 * seen.std(0), size=(64, dim))  # outliers beyond +-clip too
        # a constant input: its std is 0, and only eps keeps (x - mean) / std finite
        seen[:, 0] = 1.25
        x[:, 0] = 1.25 + rng.choice([0.0, 1e-3, -2e-3, 1.0], size=64)
        out, err = _call(fn, x.copy(), seen.copy(), eps, clip)
        if err:
            return _report(False, f"{name}(x, seen, eps, clip) raised {err}", raise_on_fail)
        got = _to_numpy(out).astype(np.float64)
        norm = Normalizer(dim, eps=eps, clip=clip)
        norm.update(seen)
        want = norm.normalize(x).astype(np.float64)
        if got.shape != want.shape:
            return _report(False, f"{name} returned shape {got.shape}, expected {want.shape}", raise_on_fail)
        if np.allclose(got, want, atol=1e-4):
            continue
        hint = ""
        if not np.isfinite(got).all():
            hint = " Some outputs are NaN or inf: divide by max(std, eps), not std."
        elif np.abs(got).max() > clip + 1e-6:
            hint = f" Outputs exceed +-clip ({clip}): clip the normalised values."
        elif np.allclose(got, np.clip((x - seen.mean(0)) / np.maximum(seen.std(0, ddof=1), eps), -clip, clip),
                         atol=1e-4):
            hint = " Use the plain (population) standard deviation, np.std(seen, axis=0), as her_lab does."
        diff = float(np.nanmax(np.abs(got - want)))
        return _report(False, f"with eps={eps}, clip={clip} the output differs from her_lab.Normalizer by up to "
                       f"{diff:.4g}.{hint}", raise_on_fail)
    return _report(True, f"{name} agrees with her_lab.Normalizer (2 random data sets, a constant input, outliers).",
                   raise_on_fail)



# ----------------------------------------------------------------------------- the goal agent and the cycle
def _small_goal_agent(seed: int, **changes: Any) -> GoalAgent:
    """A GoalAgent for 6-number observations (``_random_walk_buffer``'s) with small networks."""
    torch.manual_seed(seed)
    cfg = HERConfig(hidden_sizes=(16, 16), torch_threads=1).replace(**changes)
    return GoalAgent(cfg, obs_dim=6, goal_dim=3, act_low=-np.ones(4), act_high=np.ones(4))


@_graded
def check_goal_tensors(fn: Callable[[GoalAgent, HERBatch], Any], env_id: str = "FetchReach-v4",
                       raise_on_fail: bool = False) -> None:
    """Compare ``fn(agent, batch)`` with ``GoalAgent.tensors(batch)``: the minibatch as DDPG's
    update takes it, a dict of float32 tensors obs = s_t || g and next_obs = s_{t+1} || g
    (normalised), act = a_t, reward = r_t."""
    name = _name(fn)
    reward_fn = _fetch_reward(env_id)
    buffer = _random_walk_buffer(np.random.default_rng(0))
    agent = _small_goal_agent(0)
    agent.update_normalizers(sample_her_batch(buffer, 5_000, "future", 4, reward_fn, np.random.default_rng(1)))
    batch = sample_her_batch(buffer, 256, "future", 4, reward_fn, np.random.default_rng(2))
    out, err = _call(fn, agent, copy.deepcopy(batch))
    if err:
        return _report(False, f"{name}(agent, batch) raised {err}", raise_on_fail)
    want = agent.tensors(batch)
    if not isinstance(out, dict) or set(want) - set(out):
        got_keys = sorted(out) if isinstance(out, dict) else type(out).__name__
        return _report(False, f"{name} returned {got_keys}: return a dict with the keys {sorted(want)} "
                       "(the names DDPG.update reads)", raise_on_fail)
    for key in ("obs", "act", "reward", "next_obs"):
        if not isinstance(out[key], torch.Tensor):
            return _report(False, f"{key} is a {type(out[key]).__name__}: DDPG.update takes torch tensors "
                           "(torch.from_numpy)", raise_on_fail)
        if out[key].dtype != torch.float32:
            return _report(False, f"{key} is {out[key].dtype}: the networks' weights are float32, so are their inputs",
                           raise_on_fail)
    raw = {"s": batch.obs, "g": batch.goal, "s2": batch.next_obs}
    normed = {"s": agent.o_norm.normalize(batch.obs), "g": agent.g_norm.normalize(batch.goal),
              "s2": agent.o_norm.normalize(batch.next_obs)}
    for key, halves in (("obs", ("s", "g")), ("next_obs", ("s2", "g"))):
        got = out[key].numpy()
        expected = want[key].numpy()
        if got.shape != expected.shape:
            hint = " Concatenate the goal to the state: s || g." if got.shape[-1] == batch.obs.shape[-1] else ""
            return _report(False, f"{key} has shape {tuple(got.shape)}, expected {tuple(expected.shape)}.{hint}",
                           raise_on_fail)
        if np.allclose(got, expected, atol=1e-5):
            continue
        hint = ""
        if np.allclose(got, np.concatenate([raw[h] for h in halves], axis=-1), atol=1e-5):
            hint = " It is not normalised: states through agent.o_norm, goals through agent.g_norm."
        elif np.allclose(got, np.concatenate([normed[h] for h in halves[::-1]], axis=-1), atol=1e-5):
            hint = " The halves are swapped: the state first, then the goal (s || g), as the actor acts on."
        elif key == "next_obs" and np.allclose(
                got, np.concatenate([normed["s2"], agent.g_norm.normalize(batch.next_ag)], axis=-1), atol=1e-5):
            hint = " The goal of s_{t+1} || g is the same g as in s_t || g, not the next achieved goal."
        elif key == "next_obs" and np.allclose(got, want["obs"].numpy(), atol=1e-5):
            hint = " next_obs must be s_{t+1} || g, built from batch.next_obs."
        return _report(False, f"{key} differs from GoalAgent.tensors by up to {np.abs(got - expected).max():.3g}.{hint}",
                       raise_on_fail)
    for key in ("act", "reward"):
        if out[key].shape != want[key].shape or not torch.allclose(out[key], want[key]):
            return _report(False, f"{key} differs from GoalAgent.tensors: {key} is the batch's "
                           f"{key}, shape {tuple(want[key].shape)}", raise_on_fail)
    if "terminated" in out:
        return _report(False, "there is no 'terminated' key: Fetch episodes end by the time limit only, and a time "
                       "limit is not terminal (notebook 1)", raise_on_fail)
    return _report(True, f"{name} builds the minibatch like GoalAgent.tensors (s || g and s' || g normalised, "
                   f"{len(batch.t)} samples).", raise_on_fail)


def _cycle_setup() -> tuple[GoalAgent, HERConfig, Any, EpisodeBuffer, Any, np.random.Generator, int]:
    """A small FetchReach learner after one cycle of her_lab's run_cycle (so the buffer and
    the normalisers hold something), with in-process envs: 2 envs, 2 rounds per cycle."""
    from her_lab.agents import goal_agent_for
    from her_lab.config import her_preset
    from her_lab.envs import make_vector_env
    from her_lab.train_her import run_cycle

    cfg = her_preset("FetchReach-v4").replace(hidden_sizes=(32, 32), batch_size=64, n_batches=4, episodes_per_cycle=4,
                                              workers=1, envs_per_worker=2, torch_threads=1)
    torch.manual_seed(0)
    agent, dims, reward_fn = goal_agent_for(cfg, "FetchReach-v4", "cpu")
    T = dims["horizon"]
    buffer = EpisodeBuffer(dims["obs_dim"], dims["goal_dim"], dims["act_dim"], T, 40 * T)
    envs = make_vector_env("FetchReach-v4", cfg.num_envs, seed=0, workers=1)
    rng = np.random.default_rng(0)
    run_cycle(agent, cfg, envs, buffer, reward_fn, rng, T, episode_seed=11)
    return agent, cfg, envs, buffer, reward_fn, rng, T


@_graded
def check_cycle(fn: Callable[..., Any], raise_on_fail: bool = False) -> None:
    """Compare ``fn(agent, cfg, envs, buffer, reward_fn, rng, horizon, episode_seed)``, one cycle of
    Figure 1.2, with ``her_lab.train_her.run_cycle`` run from the same state with the same rng.

    Both start from copies of a small FetchReach learner; the episodes, the replay buffer,
    the normalisers, the update count, the networks and their targets must all agree.
    Where they do not, the first thing that differs names the step to look at.
    """
    from her_lab.train_her import run_cycle

    name = _name(fn)
    agent, cfg, envs, buffer, reward_fn, rng, T = _cycle_setup()
    try:
        theirs, ours = copy.deepcopy(agent), copy.deepcopy(agent)
        buf_theirs, buf_ours = copy.deepcopy(buffer), copy.deepcopy(buffer)
        rng_theirs, rng_ours = copy.deepcopy(rng), copy.deepcopy(rng)
        _, err = _call(fn, theirs, cfg, envs, buf_theirs, reward_fn, rng_theirs, T, 21)
        if err:
            return _report(False, f"{name}(agent, cfg, envs, buffer, reward_fn, rng, horizon, episode_seed) raised {err}",
                           raise_on_fail)
        run_cycle(ours, cfg, envs, buf_ours, reward_fn, rng_ours, T, 21)
    finally:
        envs.close()
    n = cfg.episodes_per_cycle
    new = buf_theirs.episodes_seen - buffer.episodes_seen
    if new != n:
        hint = " Store them: buffer.store(episodes)." if new == 0 else \
            f" Collect cfg.episodes_per_cycle // cfg.num_envs = {n // cfg.num_envs} rounds of cfg.num_envs episodes."
        return _report(False, f"{new} new episodes in the buffer, expected cfg.episodes_per_cycle = {n}.{hint}",
                       raise_on_fail)
    slots = (buffer.ptr + np.arange(n)) % buffer.max_episodes
    if not all(np.allclose(getattr(buf_theirs, key)[slots], getattr(buf_ours, key)[slots])
               for key in EpisodeBuffer.KEYS):
        if not np.allclose(buf_theirs.obs[slots, 0], buf_ours.obs[slots, 0]):
            hint = " They start elsewhere: reset round i with seed=episode_seed + 7 * i."
        elif np.allclose(buf_theirs.act[slots], agent.act(buf_theirs.obs[slots, :T].reshape(-1, buf_theirs.obs.shape[-1]),
                                                          buf_theirs.g[slots].reshape(-1, 3)).reshape(n, T, -1), atol=1e-5):
            hint = " The actions are the actor's own: collect with the behaviour policy, agent.act(o, g, explore=True, rng=rng)."
        else:
            hint = (" Collect them first, with the behaviour policy agent.act(o, g, explore=True, rng=rng), before "
                    "anything else draws from rng.")
        return _report(False, f"the {n} new episodes differ from run_cycle's.{hint}", raise_on_fail)
    for label, mine, want, old in (("observation", theirs.o_norm, ours.o_norm, agent.o_norm),
                                   ("goal", theirs.g_norm, ours.g_norm, agent.g_norm)):
        if mine.count == want.count and np.allclose(mine.sum, want.sum):
            continue
        if mine.count == old.count:
            hint = " They were not updated: agent.update_normalizers(batch) with the new episodes."
        elif mine.count != want.count:
            hint = (f" They saw {mine.count - old.count} new samples, expected {want.count - old.count}: len(slots) * "
                    "horizon samples of the new episodes, sample_her_batch(buffer, len(slots) * horizon, ..., slots).")
        else:
            hint = (" Update them right after storing, with the new episodes relabelled as the learner will see them "
                    "(not their original goals): sample_her_batch(buffer, len(slots) * horizon, cfg.strategy, cfg.k, "
                    "reward_fn, rng, slots).")
        return _report(False, f"the {label} normaliser differs from run_cycle's.{hint}", raise_on_fail)
    steps = theirs.ddpg.updates - agent.ddpg.updates
    if steps != cfg.n_batches:
        return _report(False, f"{steps} DDPG updates in the cycle, expected cfg.n_batches = {cfg.n_batches}: one "
                       "agent.learn(batch) per minibatch", raise_on_fail)
    polyak = cfg.polyak
    for net in ("actor", "critic"):
        target, start = _flat(getattr(theirs.ddpg, f"{net}_target")), _flat(getattr(agent.ddpg, f"{net}_target"))
        online = _flat(getattr(theirs.ddpg, net))
        if torch.equal(target, start):
            return _report(False, f"the {net}'s target did not move: update the targets once, after the "
                           "updates (agent.update_targets())", raise_on_fail)
        if not torch.allclose(target, polyak * start + (1 - polyak) * online, atol=1e-5):
            return _report(False, f"the {net}'s target is not polyak * old + (1 - polyak) * new: update the targets "
                           "ONCE per cycle, after all n_batches updates, not after each one", raise_on_fail)
    for net in ("actor", "critic"):
        if not torch.allclose(_flat(getattr(theirs.ddpg, net)), _flat(getattr(ours.ddpg, net)), atol=1e-5):
            return _report(False, f"the {net} differs from run_cycle's after the {steps} updates: sample each "
                           "minibatch with sample_her_batch(buffer, cfg.batch_size, cfg.strategy, cfg.k, reward_fn, "
                           "rng) and train on it with agent.learn(batch), after the normalisers are updated",
                           raise_on_fail)
    return _report(True, f"{name} runs a cycle like her_lab's run_cycle: {n} episodes with pi_b, stored, normalisers "
                   f"updated, {steps} updates, the targets moved once.", raise_on_fail)


# ----------------------------------------------------------------------------- comparing recipes over seeds
@_graded
def check_summary(fn: Callable[[Sequence[float]], Any], raise_on_fail: bool = False) -> None:
    """Compare ``fn(values) -> (iqm, low, high)`` with ``her_lab.stats``: the interquartile mean
    of the seeds' values and the 95% bootstrap confidence interval of that IQM.

    The IQM must agree to 1e-9; the interval within 0.03 (a bootstrap of one's own, with
    other random draws, lands that close with 10,000 resamples)."""
    from her_lab import stats

    name = _name(fn)
    rng = np.random.default_rng(0)
    cases = [rng.uniform(0.3, 1.0, size=5).round(2), np.array([0.9, 0.95, 0.2, 1.0, 0.85, 0.9]),
             rng.uniform(0.0, 1.0, size=10).round(2), np.array([0.7, 0.75, 0.8])]
    for values in cases:
        out, err = _call(fn, values.tolist())
        if err:
            return _report(False, f"{name}(values) raised {err}", raise_on_fail)
        try:
            got_iqm, low, high = (float(x) for x in out)
        except (TypeError, ValueError):
            return _report(False, f"{name} returned {out!r}: return three numbers, (iqm, low, high)", raise_on_fail)
        want = stats.iqm(values)
        shown = ", ".join(f"{v:g}" for v in values)
        if abs(got_iqm - want) > 1e-9:
            hint = ""
            if np.isclose(got_iqm, values.mean()):
                hint = " That is the plain mean: the IQM first drops the lowest and highest quarter (stats.iqm)."
            elif np.isclose(got_iqm, np.median(values)):
                hint = " That is the median: the IQM is the MEAN of the middle half (stats.iqm)."
            return _report(False, f"for the values [{shown}] the IQM is {got_iqm:.4f}, stats.iqm gives {want:.4f}.{hint}",
                           raise_on_fail)
        want_low, want_high = stats.bootstrap_ci(values)
        if abs(low - want_low) > 0.03 or abs(high - want_high) > 0.03:
            hint = ""
            if np.allclose([low, high], np.percentile(values, [2.5, 97.5]), atol=1e-6):
                hint = (" That is the spread of the values themselves: the interval is for the IQM, from resampling "
                        "the seeds (stats.bootstrap_ci).")
            elif low > high:
                hint = " low and high are swapped."
            return _report(False, f"for the values [{shown}] the interval is [{low:.3f}, {high:.3f}], "
                           f"stats.bootstrap_ci gives [{want_low:.3f}, {want_high:.3f}].{hint}", raise_on_fail)
    return _report(True, f"{name} gives the IQM and its 95% bootstrap interval like her_lab.stats ({len(cases)} sets "
                   "of seeds).", raise_on_fail)


_VERDICTS = ("mine", "baseline", "undecided")


@_graded
def check_verdict(fn: Callable[[tuple[float, float, float], tuple[float, float, float]], Any],
                  raise_on_fail: bool = False) -> None:
    """Check ``fn(mine, baseline) -> "mine" | "baseline" | "undecided"``, where each argument is
    (iqm, low, high) over seeds: a recipe wins only where its interval lies wholly above
    the other's; where the two intervals overlap, the seeds cannot tell them apart."""
    name = _name(fn)
    cases = [  # (mine, baseline, verdict, what the case shows)
        ((0.9, 0.85, 0.95), (0.6, 0.5, 0.7), "mine", "intervals apart, mine above"),
        ((0.5, 0.4, 0.6), (0.8, 0.7, 0.9), "baseline", "intervals apart, the baseline above"),
        ((0.9, 0.6, 1.0), (0.7, 0.5, 0.8), "undecided", "a higher IQM, but the intervals overlap"),
        ((0.6, 0.55, 0.65), (0.8, 0.3, 1.0), "undecided", "a lower IQM, inside a wide interval"),
        ((0.8, 0.71, 0.9), (0.6, 0.5, 0.7), "mine", "intervals apart by 0.01"),
        ((0.8, 0.8, 0.8), (0.8, 0.8, 0.8), "undecided", "equal"),
    ]
    for mine, baseline, want, what in cases:
        out, err = _call(fn, mine, baseline)
        if err:
            return _report(False, f"{name}(mine, baseline) raised {err}", raise_on_fail)
        if out not in _VERDICTS:
            return _report(False, f"{name} returned {out!r}: return one of {', '.join(map(repr, _VERDICTS))}",
                           raise_on_fail)
        if out == want:
            continue
        hint = ""
        if want == "undecided":
            hint = (" Overlapping intervals mean the seeds cannot tell the two apart, whichever IQM is higher: "
                    "a winner needs its low end above the other's high end.")
        elif out != "undecided":
            hint = " mine and baseline look swapped."
        return _report(False, f"for mine = {mine} and baseline = {baseline} ({what}) the verdict is {want!r}, "
                       f"{name} says {out!r}.{hint}", raise_on_fail)
    return _report(True, f"{name} calls a winner only where the intervals do not overlap ({len(cases)} cases).",
                   raise_on_fail)


@_graded
def check_predictions(fn: Callable[[], Any], variants: Sequence[str] = (), raise_on_fail: bool = False) -> None:
    """Check that ``fn()`` returns a prediction for every variant: a dict {variant: final test
    success in [0, 1]}. Any numbers pass: a prediction is graded for being written down
    before the run, not for being right."""
    name = _name(fn)
    out, err = _call(fn)
    if err:
        return _report(False, f"{name}() raised {err}", raise_on_fail)
    if not isinstance(out, dict):
        return _report(False, f"{name}() returned a {type(out).__name__}: return a dict {{variant: predicted "
                       "success}}", raise_on_fail)
    missing = [v for v in variants if v not in out or out[v] is None]
    if missing:
        return _report(False, f"no prediction for {', '.join(map(repr, missing))}: give every variant a number",
                       raise_on_fail)
    bad = [v for v in variants if not isinstance(out[v], int | float) or not 0.0 <= out[v] <= 1.0]
    if bad:
        return _report(False, f"the predictions for {', '.join(map(repr, bad))} are not success rates in [0, 1]",
                       raise_on_fail)
    said = ", ".join(f"{v} {out[v]:.2f}" for v in variants)
    return _report(True, f"predictions written down before the run: {said}.", raise_on_fail)


# ----------------------------------------------------------------------------- experiments
Runs = dict[str, list[list[dict[str, Any]]]]
"""Per variant, one list of metrics rows (train_her's, one per epoch) for each seed."""


def run_variants(env_id: str, configs: dict[str, HERConfig], seeds: Sequence[int],
                 samplers: dict[str, Sampler] | None = None) -> Runs:
    """Train every (variant, seed) with ``train_her``, one run after the other, and return
    each run's metrics rows. ``samplers`` gives a variant its own relabelling sampler
    (``train_her(..., sampler=)``); a variant whose sampler is still an exercise stub is
    skipped with a note, so a notebook runs before the exercise is done."""
    from her_lab.train_her import train_her

    runs: Runs = {}
    for name, cfg in configs.items():
        sampler = (samplers or {}).get(name)
        for seed in seeds:
            start = time.perf_counter()
            try:
                rows = train_her(env_id, cfg, seed=seed, progress=False, sampler=sampler).metrics
            except NotImplementedError as stub:
                print(f"{name}: skipped, its sampler {_name(sampler)} still raises NotImplementedError ({stub})")
                break
            runs.setdefault(name, []).append(rows)
            curve = " ".join(f"{r['test_success']:.2f}" for r in rows)
            print(f"{name:>18}, seed {seed}: test success by epoch {curve} ({rows[-1]['env_steps']:,} env steps, "
                  f"{time.perf_counter() - start:.0f} s)", flush=True)
    return runs


def final_success(runs: Runs) -> dict[str, list[float]]:
    """Each variant's last test success, one value per seed."""
    return {name: [rows[-1]["test_success"] for rows in per_seed] for name, per_seed in runs.items()}


def plot_variants(runs: Runs, title: str, dpi: int = 80) -> Figure:
    """Left: each variant's median test success over env steps, with the band between its
    lowest and highest seed. Right: each seed's final success (dots) and their IQM (bar)."""
    from her_lab import stats

    fig = Figure(figsize=(10, 3.4), dpi=dpi)
    left, right = fig.subplots(1, 2, gridspec_kw={"width_ratios": [3, 2]})
    finals = final_success(runs)
    for i, (name, per_seed) in enumerate(runs.items()):
        color = f"C{i}"
        n = min(len(rows) for rows in per_seed)
        steps = [r["env_steps"] for r in per_seed[0][:n]]
        success = np.array([[r["test_success"] for r in rows[:n]] for rows in per_seed])
        left.plot(steps, np.median(success, axis=0), marker="o", markersize=3, color=color, label=name)
        left.fill_between(steps, success.min(axis=0), success.max(axis=0), color=color, alpha=0.15)
        right.bar(i, stats.iqm(finals[name]), color=color, alpha=0.35)
        right.scatter(np.full(len(finals[name]), i), finals[name], color=color, zorder=3, s=18)
    left.set(xlabel="env steps", ylabel="test success", title=title, ylim=(-0.05, 1.05))
    left.grid(alpha=0.3)
    left.legend(fontsize=8, loc="lower right")
    right.set_xticks(range(len(runs)), list(runs), rotation=20, fontsize=8)
    right.set(ylabel="final test success", title="final: each seed (dots), IQM (bar)", ylim=(-0.05, 1.05))
    right.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return fig


def compare_with_predictions(predictions: Callable[[], dict[str, float]], runs: Runs) -> None:
    """Print each variant's predicted final success beside the IQM and the seeds' values."""
    from her_lab import stats

    try:
        guessed = predictions()
    except NotImplementedError:
        guessed = {}
        print(f"({_name(predictions)} is not written yet: no predictions to compare)")
    for name, values in final_success(runs).items():
        mine = guessed.get(name)
        said = "   -" if mine is None else f"{mine:4.2f}"
        seeds = ", ".join(f"{v:.2f}" for v in values)
        print(f"{name:>18}: predicted {said}, measured IQM {stats.iqm(values):.2f} (seeds: {seeds})")


__all__ = [
    "check_clipped_targets", "check_critic_targets", "check_cycle", "check_ddpg_update", "check_future_strategy",
    "check_goal_tensors", "check_her_batch", "check_normalize", "check_predictions", "check_relabel_batch",
    "check_reward_function", "check_soft_update", "check_strategy_sampler", "check_summary", "check_verdict",
    "compare_with_predictions", "final_success", "find_asset", "plot_variants", "run_variants", "show_source",
]
