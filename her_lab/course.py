"""Helpers for the course notebooks: exercise checks, source listings, shipped assets.

Every ``check_*`` function runs a learner's function and her_lab's on the same random
inputs and prints one line that starts with PASS or FAIL (with the first difference found
and, where it can tell, the likely mistake). It returns nothing, so a check cell shows
only that line. It catches the learner's exceptions and reports them as a FAIL, so a
notebook keeps running; tests pass ``raise_on_fail=True`` to turn a FAIL into an
AssertionError.

Nothing here re-implements the algorithm: the reference answers are her_lab's own
functions (``soft_update``, ``critic_targets``, ``hindsight_goal_indices``,
``Normalizer``, the env's ``compute_reward``).
"""

from __future__ import annotations

import copy
import inspect
import textwrap
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from her_lab.ddpg import critic_targets, soft_update
from her_lab.her import GoalStrategy, hindsight_goal_indices
from her_lab.normalizer import Normalizer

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
            with torch.no_grad():
                _, err = _call(fn, theirs, source, tau)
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


# ----------------------------------------------------------------------------- HER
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


__all__ = [
    "check_critic_targets", "check_future_strategy", "check_normalize", "check_reward_function",
    "check_soft_update", "find_asset", "show_source",
]
