"""Replay memories: transitions for DDPG (Figure 1.1's R), whole episodes for HER.

HER needs whole episodes because the goals it substitutes are achieved goals from the
same episode's later steps; a transition buffer has forgotten which steps came after.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from her_lab.task_metrics import goal_travel


class ReplayBuffer:
    """Ring buffer of (s, a, r, s', terminated) with uniform minibatches.

    Once full, the oldest transition is overwritten first.
    """

    def __init__(self, obs_dim: int, act_dim: int, capacity: int):
        if capacity <= 0:
            raise ValueError(f"capacity must be positive, got {capacity}")
        self.capacity = capacity
        self.obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.act = np.zeros((capacity, act_dim), dtype=np.float32)
        self.reward = np.zeros(capacity, dtype=np.float32)
        self.terminated = np.zeros(capacity, dtype=np.float32)
        self.ptr = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def add(self, obs: np.ndarray, act: np.ndarray, reward: float, next_obs: np.ndarray, terminated: bool) -> None:
        """Store one transition (Figure 1.1: "store transition (s_t, a_t, r_t, s_{t+1}) in R")."""
        i = self.ptr
        self.obs[i], self.act[i], self.reward[i] = obs, act, reward
        self.next_obs[i], self.terminated[i] = next_obs, float(terminated)
        self.ptr = (self.ptr + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """A uniform random minibatch of N transitions (with replacement)."""
        if self.size == 0:
            raise RuntimeError("cannot sample from an empty replay buffer; add transitions first")
        idx = rng.integers(0, self.size, size=batch_size)
        return {"obs": self.obs[idx], "act": self.act[idx], "reward": self.reward[idx],
                "next_obs": self.next_obs[idx], "terminated": self.terminated[idx]}

    def state_dict(self) -> dict[str, Any]:
        n = self.size
        return {"obs": self.obs[:n].copy(), "next_obs": self.next_obs[:n].copy(), "act": self.act[:n].copy(),
                "reward": self.reward[:n].copy(), "terminated": self.terminated[:n].copy(), "ptr": self.ptr}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore ``state_dict()``'s arrays (a state saved with the older key "rew" loads too)."""
        if "rew" in state and "reward" not in state:
            state = {**state, "reward": state["rew"]}
        n = len(state["reward"])
        for key in ("obs", "next_obs", "act", "reward", "terminated"):
            getattr(self, key)[:n] = state[key]
        self.size, self.ptr = n, int(state["ptr"])


class EpisodeBuffer:
    """Whole episodes of a goal env, ring-buffered; capacity counted in transitions.

    Per episode: ``obs`` (T+1, obs_dim) and ``ag`` (T+1, goal_dim) hold s_0..s_T and the
    achieved goals ag_0..ag_T; ``g`` (T, goal_dim) and ``act`` (T, act_dim) hold the
    desired goal and action of each of the T transitions; ``travel`` (derived from ``ag``,
    ``task_metrics.goal_travel``) how far the achieved goal got from its start, kept per episode
    for the replay that favours episodes that moved the object (``her.sample_her_batch``).
    """

    KEYS = ("obs", "ag", "g", "act")

    def __init__(self, obs_dim: int, goal_dim: int, act_dim: int, horizon: int, capacity_transitions: int):
        self.horizon = horizon
        self.max_episodes = max(1, capacity_transitions // horizon)
        n, T = self.max_episodes, horizon
        self.obs = np.zeros((n, T + 1, obs_dim), dtype=np.float32)
        self.ag = np.zeros((n, T + 1, goal_dim), dtype=np.float32)
        self.g = np.zeros((n, T, goal_dim), dtype=np.float32)
        self.act = np.zeros((n, T, act_dim), dtype=np.float32)
        self.travel = np.zeros(n, dtype=np.float32)
        self.ptr = 0
        self.n_episodes = 0
        self.episodes_seen = 0

    def __len__(self) -> int:
        """Stored transitions."""
        return self.n_episodes * self.horizon

    def store(self, episodes: dict[str, np.ndarray]) -> np.ndarray:
        """Add a batch of E episodes (arrays with a leading axis E); returns their slots."""
        e = episodes["act"].shape[0]
        if episodes["act"].shape[1] != self.horizon:
            raise ValueError(f"episodes have {episodes['act'].shape[1]} steps, buffer expects {self.horizon}")
        slots = (self.ptr + np.arange(e)) % self.max_episodes
        for key in self.KEYS:
            getattr(self, key)[slots] = episodes[key]
        self.travel[slots] = goal_travel(self.ag[slots])
        self.ptr = int((self.ptr + e) % self.max_episodes)
        self.n_episodes = min(self.n_episodes + e, self.max_episodes)
        self.episodes_seen += e
        return slots

    def state_dict(self) -> dict[str, Any]:
        n = self.n_episodes
        out: dict[str, Any] = {key: getattr(self, key)[:n].copy() for key in self.KEYS}
        out.update(ptr=self.ptr, episodes_seen=self.episodes_seen)
        return out

    def load_state_dict(self, state: dict[str, Any]) -> None:
        n = len(state["act"])
        if n > self.max_episodes:
            raise ValueError(f"saved buffer holds {n} episodes, this one only {self.max_episodes}")
        for key in self.KEYS:
            getattr(self, key)[:n] = state[key]
        self.travel[:n] = goal_travel(self.ag[:n])
        self.n_episodes, self.ptr = n, int(state["ptr"])
        self.episodes_seen = int(state.get("episodes_seen", n))
