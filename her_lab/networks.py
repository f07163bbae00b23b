"""The actor mu(s) and the critic Q(s, a) (report section 1.3).

Two families:

* ``PaperActor`` / ``PaperCritic``: the DDPG paper's low-dimensional networks, two hidden
  layers (400, 300), the action joining the critic at its *second* hidden layer, fan-in
  uniform initialisation and final layers in U(-3e-3, 3e-3).
* ``MLPActor`` / ``MLPCritic``: the HER networks, a plain MLP on observation || goal
  (|| action for the critic), as in the HER paper and the reference implementations.
"""

from __future__ import annotations

import math

import torch
from torch import nn


def fan_in_uniform_(layer: nn.Linear) -> None:
    """U(-1/sqrt(f), 1/sqrt(f)) for weights and biases, f the layer's fan-in."""
    bound = 1.0 / math.sqrt(layer.weight.shape[1])
    nn.init.uniform_(layer.weight, -bound, bound)
    nn.init.uniform_(layer.bias, -bound, bound)


def final_uniform_(layer: nn.Linear, bound: float) -> None:
    """U(-bound, bound): initial actions and Q-values near zero."""
    nn.init.uniform_(layer.weight, -bound, bound)
    nn.init.uniform_(layer.bias, -bound, bound)


class ActionScale(nn.Module):
    """Maps tanh's (-1, 1) onto the env's [low, high] box."""

    def __init__(self, low: torch.Tensor, high: torch.Tensor):
        super().__init__()
        self.register_buffer("center", (high + low) / 2)
        self.register_buffer("half_range", (high - low) / 2)

    def forward(self, squashed: torch.Tensor) -> torch.Tensor:
        return self.center + self.half_range * squashed

    def unit(self, action: torch.Tensor) -> torch.Tensor:
        """The inverse: an action in [low, high] back to [-1, 1] (its centre to 0)."""
        return (action - self.center) / self.half_range


class PaperActor(nn.Module):
    """mu(s | theta^mu): s (B, obs_dim) -> a (B, act_dim), inside [low, high]."""

    def __init__(self, obs_dim: int, low: torch.Tensor, high: torch.Tensor,
                 hidden: tuple[int, int] = (400, 300), final_init: float = 3e-3):
        super().__init__()
        self.fc1 = nn.Linear(obs_dim, hidden[0])
        self.fc2 = nn.Linear(hidden[0], hidden[1])
        self.out = nn.Linear(hidden[1], low.numel())
        fan_in_uniform_(self.fc1)
        fan_in_uniform_(self.fc2)
        final_uniform_(self.out, final_init)
        self.scale = ActionScale(low, high)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        h = torch.relu_(self.fc2(torch.relu_(self.fc1(obs))))
        return self.scale(torch.tanh(self.out(h)))


class PaperCritic(nn.Module):
    """Q(s, a | theta^Q): (B, obs_dim), (B, act_dim) -> (B,). The action enters layer 2."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, int] = (400, 300),
                 final_init: float = 3e-3):
        super().__init__()
        self.fc1 = nn.Linear(obs_dim, hidden[0])
        self.fc2 = nn.Linear(hidden[0] + act_dim, hidden[1])
        self.out = nn.Linear(hidden[1], 1)
        fan_in_uniform_(self.fc1)
        fan_in_uniform_(self.fc2)
        final_uniform_(self.out, final_init)

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        h = torch.relu_(self.fc1(obs))  # in place, as in ``mlp``
        h = torch.relu_(self.fc2(torch.cat([h, act], dim=-1)))
        return self.out(h).squeeze(-1)


class Float32Linear(nn.Linear):
    """A Linear that stays float32 under bf16 autocast (``HERConfig.bf16_matmuls``, ``her_lab.mixed_precision``).

    For an MLP's first and last layers. The last one writes Q-values and actions: in
    bfloat16 (8 bits of mantissa) a Q between -4 and -8 moves in steps of 0.03, while on
    FetchPush the critic's early TD errors are ~0.1 (critic loss 0.004-0.04 in the first
    20 epochs): rounding would add a tenth of that as noise. The first layer is a thin
    matmul (in_dim ~30) that runs slower in bf16 than in float32 on the CPU. Outside
    autocast it is exactly ``nn.Linear``.
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        with torch.autocast(x.device.type, enabled=False):
            return super().forward(x.float())


def mlp(in_dim: int, hidden: tuple[int, ...], out_dim: int) -> nn.Sequential:
    """Linear -> ReLU for each hidden width, then a linear output layer.

    The ReLUs work in place on their Linear's output (which nothing else keeps): the same
    numbers, one tensor allocation less per layer (benchmarks/RESULTS.md, Performance). The
    first and last layers are ``Float32Linear``: only the hidden layers' matmuls go to bf16
    when it is on.
    """
    layers: list[nn.Module] = []
    for i, width in enumerate(hidden):
        linear = Float32Linear if i == 0 else nn.Linear
        layers += [linear(in_dim, width), nn.ReLU(inplace=True)]
        in_dim = width
    layers.append(Float32Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


class MLPActor(nn.Module):
    """pi(s || g): (B, in_dim) -> (B, act_dim) in [low, high]."""

    def __init__(self, in_dim: int, low: torch.Tensor, high: torch.Tensor, hidden: tuple[int, ...]):
        super().__init__()
        self.net = mlp(in_dim, hidden, low.numel())
        self.scale = ActionScale(low, high)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.scale(torch.tanh(self.net(obs)))


class MLPCritic(nn.Module):
    """Q(s || g, a): (B, in_dim), (B, act_dim) -> (B,). The action enters scaled to [-1, 1]."""

    def __init__(self, in_dim: int, low: torch.Tensor, high: torch.Tensor, hidden: tuple[int, ...]):
        super().__init__()
        self.net = mlp(in_dim + low.numel(), hidden, 1)
        # The half-range is stored with the weights (checkpoints hold it); the centre is 0 for
        # every env in the course and comes from the env's box when the critic is built.
        self.register_buffer("act_half_range", (high - low) / 2)
        self.register_buffer("act_center", (high + low) / 2, persistent=False)

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        unit_act = (act - self.act_center) / self.act_half_range
        return self.net(torch.cat([obs, unit_act], dim=-1)).squeeze(-1)
