"""bfloat16 matmuls for DDPG's updates (``HERConfig.bf16_matmuls``), kept outside ``DDPG.update``.

``BF16MatmulDDPG.update`` is ``DDPG.update`` with every network's forward pass run under
``torch.autocast(bfloat16)``: the hidden layers' matmuls go to bfloat16, while the MLPs'
first and last layers (``networks.Float32Linear``), the weights, the losses, the backward
passes' float32 ops and Adam stay float32. Acting (``act``, ``q_value``) stays float32.

Why forward passes only: autocast also lowers the matmuls of a backward pass run inside it,
those of the float32 layers included; ``torch.autocast`` is meant to wrap the forward
passes and the losses, not ``loss.backward()``.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

import torch
from torch import nn

from her_lab.ddpg import DDPG, Batch


@contextlib.contextmanager
def bf16_forward_passes(*networks: nn.Module, device_type: str = "cpu") -> Iterator[None]:
    """While open, each network's forward pass runs under bfloat16 autocast and returns float32.

    Outside the block the networks are untouched: the same parameters, state_dict and
    float32 forward passes.
    """
    open_contexts: list[torch.autocast] = []

    def enter(module: nn.Module, args: Any) -> None:
        context = torch.autocast(device_type, dtype=torch.bfloat16)
        context.__enter__()
        open_contexts.append(context)

    def leave(module: nn.Module, args: Any, output: torch.Tensor) -> torch.Tensor:
        open_contexts.pop().__exit__(None, None, None)
        return output.float()

    handles = []
    try:
        for net in networks:
            handles.append(net.register_forward_pre_hook(enter))
            handles.append(net.register_forward_hook(leave, always_call=True))
        yield
    finally:
        for handle in handles:
            handle.remove()


class BF16MatmulDDPG(DDPG):
    """``DDPG`` whose updates run the four networks' forward passes in bfloat16 autocast."""

    def update(self, batch: Batch) -> dict[str, float]:
        """``DDPG.update`` inside ``bf16_forward_passes`` of actor, critic and their targets."""
        nets = (self.actor, self.critic, self.actor_target, self.critic_target)
        with bf16_forward_passes(*nets, device_type=self.device.type):
            return super().update(batch)


__all__ = ["BF16MatmulDDPG", "bf16_forward_passes"]
