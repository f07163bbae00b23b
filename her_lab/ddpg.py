"""DDPG's update (report Figure 1.1, the lines inside the time-step loop).

The math lives in small pure functions a notebook cell can call and a test can check:

* ``critic_targets``  y_i = r_i + gamma * (1 - d_i) * Q'(s_{i+1}, mu'(s_{i+1}))
* ``critic_loss``     L = 1/N sum_i (y_i - Q(s_i, a_i))^2
* ``actor_loss``      -1/N sum_i Q(s_i, mu(s_i))   (its gradient is the sampled policy gradient)
* ``soft_update``     theta' <- tau * theta + (1 - tau) * theta'

``DDPG`` holds the four networks and the two optimisers and applies them in order.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import torch
from torch import nn

Batch = dict[str, torch.Tensor]


def critic_targets(
    rewards: torch.Tensor,
    next_q: torch.Tensor,
    gamma: float,
    terminated: torch.Tensor | None = None,
    clip: tuple[float, float] | None = None,
) -> torch.Tensor:
    """y = r + gamma * (1 - terminated) * Q'(s', mu'(s')), optionally clipped.

    Args:
        rewards: r_i, shape (B,).
        next_q: Q'(s_{i+1}, mu'(s_{i+1})) from the *target* networks, shape (B,).
        gamma: discount in [0, 1).
        terminated: 1.0 where s_{i+1} is a true terminal state, shape (B,). A time-limit
            truncation is NOT terminal: the state still has a future, so its value is
            bootstrapped like any other. Pass None when nothing terminates (Fetch).
        clip: (low, high) bounds for y. With rewards in {-1, 0} every return lies in
            [-1/(1-gamma), 0]; clipping keeps early, wild Q' estimates inside it.
    """
    not_done = 1.0 if terminated is None else 1.0 - terminated
    y = rewards + gamma * not_done * next_q
    if clip is not None:
        y = y.clamp(clip[0], clip[1])
    return y


def critic_loss(q: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Mean squared Bellman error 1/N sum_i (y_i - Q(s_i, a_i))^2; y carries no gradient."""
    return (y.detach() - q).pow(2).mean()


def actor_loss(q_of_pi: torch.Tensor, scaled_actions: torch.Tensor | None = None, action_l2: float = 0.0) -> torch.Tensor:
    """-mean Q(s, mu(s)) (+ action_l2 * mean u^2, the HER action penalty).

    ``scaled_actions`` u are mu(s) mapped to [-1, 1] (``ActionScale.unit``: mu(s)/max_u for a
    box centred on 0). Descending this loss ascends J: with ``action_l2 = 0`` its gradient
    through Q and mu is exactly the sampled deterministic policy gradient of Figure 1.1; the
    penalty adds a pull of the actions towards the box's centre.
    """
    loss = -q_of_pi.mean()
    if action_l2 and scaled_actions is not None:
        loss = loss + action_l2 * scaled_actions.pow(2).mean()
    return loss


@torch.no_grad()
def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """theta' <- tau * theta + (1 - tau) * theta', in place, for every parameter.

    tau = 1 is a hard copy; HER's ``polyak`` p is tau = 1 - p.
    """
    if not 0.0 <= tau <= 1.0:
        raise ValueError(f"tau must be in [0, 1], got {tau}")
    for t, s in zip(target.parameters(), source.parameters(), strict=True):
        t.lerp_(s, tau)


def _adam(params, **kwargs: float) -> torch.optim.Adam:
    """Adam with the fused kernel (several times faster per step on CPU for small nets)."""
    params = list(params)
    try:
        return torch.optim.Adam(params, fused=True, **kwargs)
    except (RuntimeError, TypeError):  # an older torch or an unsupported device
        return torch.optim.Adam(params, **kwargs)


class DDPG:
    """Actor, critic, their targets and optimisers; ``update`` is one step of Figure 1.1."""

    def __init__(
        self,
        actor: nn.Module,
        critic: nn.Module,
        *,
        actor_lr: float,
        critic_lr: float,
        gamma: float,
        critic_weight_decay: float = 0.0,
        target_clip: tuple[float, float] | None = None,
        action_l2: float = 0.0,
        device: torch.device | str = "cpu",
    ):
        self.device = torch.device(device)
        self.actor = actor.to(self.device)
        self.critic = critic.to(self.device)
        # Figure 1.1, line 2: targets start as exact copies.
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = _adam(self.actor.parameters(), lr=actor_lr)
        self.critic_opt = _adam(self.critic.parameters(), lr=critic_lr, weight_decay=critic_weight_decay)
        self.gamma = gamma
        self.target_clip = target_clip
        self.action_l2 = action_l2
        self.updates = 0

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic mu(s) for a batch (B, obs_dim) or one observation (obs_dim,)."""
        x = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
        return self.actor(x).cpu().numpy()

    @torch.no_grad()
    def q_value(self, obs: np.ndarray, act: np.ndarray) -> np.ndarray:
        """Q(s, a) for a batch; returns shape (B,)."""
        o = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
        a = torch.as_tensor(act, dtype=torch.float32, device=self.device)
        return self.critic(o, a).cpu().numpy()

    def update(self, batch: Batch) -> dict[str, float]:
        """One optimisation step on a minibatch with keys obs, act, reward, next_obs, [terminated]."""
        obs, act, reward, next_obs = batch["obs"], batch["act"], batch["reward"], batch["next_obs"]
        # Set y_i = r_i + gamma Q'(s_{i+1}, mu'(s_{i+1})): target networks, no gradient
        # (r_i alone after a terminal step; clipped to target_clip when one is set).
        with torch.no_grad():
            next_q = self.critic_target(next_obs, self.actor_target(next_obs))
            y = critic_targets(reward, next_q, self.gamma, batch.get("terminated"), self.target_clip)
        # Update the critic by minimising L = 1/N sum (y_i - Q(s_i, a_i))^2.
        q = self.critic(obs, act)
        loss_q = critic_loss(q, y)
        self.critic_opt.zero_grad(set_to_none=True)
        loss_q.backward()
        self.critic_opt.step()
        # Update the actor with the sampled policy gradient. Q is frozen so that this
        # step moves only theta^mu (and skips computing gradients nobody uses).
        self.critic.requires_grad_(False)
        pi = self.actor(obs)
        q_of_pi = self.critic(obs, pi)
        loss_pi = actor_loss(q_of_pi, self.actor.scale.unit(pi), self.action_l2)
        self.actor_opt.zero_grad(set_to_none=True)
        loss_pi.backward()
        self.actor_opt.step()
        self.critic.requires_grad_(True)
        self.updates += 1
        return {
            "critic_loss": loss_q.item(),
            "actor_loss": loss_pi.item(),
            "mean_q": q.detach().mean().item(),
            "q_std": q.detach().std(correction=0).item(),
        }

    def update_targets(self, tau: float) -> None:
        """Figure 1.1, last lines: soft-update both target networks."""
        soft_update(self.critic_target, self.critic, tau)
        soft_update(self.actor_target, self.actor, tau)

    def state_dict(self) -> dict[str, Any]:
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "actor_target": self.actor_target.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            # deep copies: Adam's state_dict shares its moment tensors with the live optimiser
            "actor_opt": copy.deepcopy(self.actor_opt.state_dict()),
            "critic_opt": copy.deepcopy(self.critic_opt.state_dict()),
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.actor_target.load_state_dict(state["actor_target"])
        self.critic_target.load_state_dict(state["critic_target"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.updates = int(state["updates"])
