"""Hindsight relabelling (report Figure 1.2, the inner "for g' in G" loop).

Where the pseudocode stores k extra copies of each transition, this module does what
the reference implementations do: it stores each episode once and relabels *when a
minibatch is sampled*. A sampled transition (s_t, a_t, s_{t+1}) keeps its own goal g with
probability 1/(1+k) and gets a hindsight goal g' with probability k/(1+k), which is
the same mixture as storing the original plus k relabelled copies.

Index conventions (episode of T steps; ag_0..ag_T are the achieved goals of s_0..s_T):

* the transition t goes from s_t to s_{t+1}, t in [0, T-1];
* its reward is r(ag_{t+1}, g'): the goal counts as reached if the *next* state
  achieves it, because that is the state the action a_t produced;
* ``final``   g' = ag_T;
* ``future``  g' = ag_j with j uniform in [t+1, T], the steps *after* the transition
  (j = t+1 gives reward 0 at once: the transition achieved its own goal);
* ``episode`` g' = ag_j with j uniform in [0, T], anywhere in the same episode;
* ``random``  g' = ag_j of a uniformly chosen stored episode, j uniform in [0, T];
* ``none``    never relabel (plain DDPG with sparse rewards, for ablations).
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from her_lab.buffers import EpisodeBuffer
from her_lab.task_metrics import MOVED_METRES

RewardFn = Callable[[np.ndarray, np.ndarray, object], np.ndarray]
"""env.unwrapped.compute_reward(achieved_goal, desired_goal, info), batched over axis 0."""


class GoalStrategy(enum.StrEnum):
    """The strategy S of Figure 1.2 for choosing replay goals."""

    FINAL = "final"
    FUTURE = "future"
    EPISODE = "episode"
    RANDOM = "random"
    NONE = "none"

    @classmethod
    def parse(cls, name: "str | GoalStrategy") -> "GoalStrategy":
        if isinstance(name, GoalStrategy):
            return name
        try:
            return cls(name)
        except ValueError:
            raise ValueError(
                f"unknown goal strategy {name!r}; choose one of {[s.value for s in cls]}"
            ) from None


RELABELLING_STRATEGIES: tuple[str, ...] = tuple(s.value for s in GoalStrategy if s is not GoalStrategy.NONE)
"""The strategies that give hindsight goals (all but ``none``), in the order the debugger shows them."""


def relabel_probability(strategy: GoalStrategy | str, k: int) -> float:
    """1 - 1/(1+k): the chance that a sampled transition gets a hindsight goal."""
    if k < 0:
        raise ValueError(f"k must be >= 0, got {k}")
    return 0.0 if GoalStrategy.parse(strategy) == GoalStrategy.NONE else 1.0 - 1.0 / (1.0 + k)


def hindsight_goal_indices(
    strategy: GoalStrategy | str,
    episode: np.ndarray,
    t: np.ndarray,
    horizon: int,
    n_episodes: int,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """Where each hindsight goal comes from: (source episode, source step) per transition.

    Args:
        episode, t: shape (B,), the sampled transitions (episode slot, step in [0, T-1]).
        horizon: T. n_episodes: episodes stored (for ``random``).
    Returns: (goal_episode, goal_step), shape (B,) each, goal_step in [0, T].
    """
    strategy = GoalStrategy.parse(strategy)
    b = len(t)
    if strategy == GoalStrategy.FINAL:
        return episode.copy(), np.full(b, horizon)
    if strategy == GoalStrategy.FUTURE:
        # floor(u * (T - t)) is uniform in [0, T-t-1]; +t+1 maps it onto [t+1, T].
        offset = (rng.random(b) * (horizon - t)).astype(np.int64)
        return episode.copy(), t + 1 + offset
    if strategy == GoalStrategy.EPISODE:
        return episode.copy(), rng.integers(0, horizon + 1, size=b)
    if strategy == GoalStrategy.RANDOM:
        return rng.integers(0, n_episodes, size=b), rng.integers(0, horizon + 1, size=b)
    raise ValueError("strategy 'none' has no hindsight goals")


@dataclass
class HERBatch:
    """A relabelled minibatch, raw (unnormalised). Shapes: (B, dim) or (B,).

    ``relabelled`` says which goals are hindsight goals; ``goal_episode`` and
    ``goal_step`` say which achieved goal they are (-1 where the goal is the original).
    """

    obs: np.ndarray
    act: np.ndarray
    goal: np.ndarray
    next_obs: np.ndarray
    next_ag: np.ndarray
    reward: np.ndarray
    episode: np.ndarray
    t: np.ndarray
    relabelled: np.ndarray
    goal_episode: np.ndarray
    goal_step: np.ndarray


def sample_her_batch(
    buffer: EpisodeBuffer,
    batch_size: int,
    strategy: GoalStrategy | str,
    k: int,
    reward_fn: RewardFn,
    rng: np.random.Generator,
    episodes: np.ndarray | None = None,
    moved_share: float = 0.0,
) -> HERBatch:
    """Sample B transitions uniformly, relabel a share 1 - 1/(1+k), recompute rewards.

    ``episodes`` restricts sampling to those buffer slots (the normaliser uses the batch
    of episodes just collected). ``moved_share`` > 0 draws that share of the batch from the
    episodes whose achieved goal moved ``MOVED_METRES`` or more (``EpisodeBuffer.travel``;
    uniform while there are none): a simple prioritised replay, since only those teach how
    actions move the object. All of it is batched numpy: no per-transition loop.
    """
    if buffer.n_episodes == 0:
        raise RuntimeError("the episode buffer is empty: store at least one episode before sampling")
    strategy = GoalStrategy.parse(strategy)
    T = buffer.horizon
    pool = np.arange(buffer.n_episodes) if episodes is None else np.asarray(episodes)
    ep = pool[rng.integers(0, len(pool), size=batch_size)]
    if moved_share > 0 and episodes is None:
        moved = np.flatnonzero(buffer.travel[:buffer.n_episodes] >= MOVED_METRES)
        if len(moved):
            from_moved = rng.random(batch_size) < moved_share
            ep[from_moved] = moved[rng.integers(0, len(moved), size=int(from_moved.sum()))]
    t = rng.integers(0, T, size=batch_size)
    goal = buffer.g[ep, t].copy()
    goal_episode = np.full(batch_size, -1)
    goal_step = np.full(batch_size, -1)
    relabelled = rng.random(batch_size) < relabel_probability(strategy, k)
    if relabelled.any():
        src_ep, src_step = hindsight_goal_indices(
            strategy, ep[relabelled], t[relabelled], T, buffer.n_episodes, rng
        )
        goal[relabelled] = buffer.ag[src_ep, src_step]
        goal_episode[relabelled], goal_step[relabelled] = src_ep, src_step
    next_ag = buffer.ag[ep, t + 1]
    # r_t = r(s_t, a_t, g') is read off the NEXT achieved goal ag_{t+1}.
    reward = np.asarray(reward_fn(next_ag, goal, None), dtype=np.float32)
    return HERBatch(
        obs=buffer.obs[ep, t], act=buffer.act[ep, t], goal=goal, next_obs=buffer.obs[ep, t + 1],
        next_ag=next_ag, reward=reward, episode=ep, t=t, relabelled=relabelled,
        goal_episode=goal_episode, goal_step=goal_step,
    )


def candidate_goals(
    ag: np.ndarray,
    t: int,
    strategy: GoalStrategy | str,
    k: int,
    rng: np.random.Generator,
    other_episodes: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The k hindsight goals G = S(episode) for one transition t, as the debugger draws them.

    Args:
        ag: ag_0..ag_T of one episode, shape (T+1, goal_dim).
        other_episodes: achieved goals of other stored episodes, shape (E, T+1, goal_dim),
            only needed for ``random``.
    Returns: goals (k, goal_dim) and their source steps (k,).
    """
    T = ag.shape[0] - 1
    if not 0 <= t < T:
        raise ValueError(f"transition index t={t} out of range [0, {T - 1}]")
    strategy = GoalStrategy.parse(strategy)
    if strategy == GoalStrategy.NONE or k == 0:
        return np.zeros((0, ag.shape[1]), dtype=ag.dtype), np.zeros(0, dtype=np.int64)
    pool = ag[None] if other_episodes is None else other_episodes
    src_ep, src_step = hindsight_goal_indices(strategy, np.zeros(k, dtype=np.int64), np.full(k, t), T, len(pool), rng)
    if strategy == GoalStrategy.RANDOM:
        return pool[src_ep, src_step], src_step
    return ag[src_step], src_step
