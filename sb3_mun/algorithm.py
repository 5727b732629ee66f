"""SB3's DQN with an optional bfloat16 autocast of the gradient updates."""

from __future__ import annotations

from typing import Optional

import torch
from stable_baselines3 import DQN

AMP_MODES = (None, "bf16")


class MUNDQN(DQN):
    """:class:`stable_baselines3.DQN` plus ``amp``: ``None`` (fp32) or ``"bf16"``.

    With ``amp="bf16"`` each ``train()`` call (target and online forward passes, Huber
    loss, backward) runs under ``torch.autocast(dtype=torch.bfloat16)``; weights, optimizer
    state and action selection stay fp32. Everything else is SB3's DQN unchanged.
    """

    amp: Optional[str] = None

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        if self.amp not in AMP_MODES:
            raise ValueError(f"amp={self.amp!r}: expected one of {AMP_MODES}")
        if self.amp == "bf16":
            with torch.autocast(device_type=self.device.type, dtype=torch.bfloat16):
                return super().train(gradient_steps, batch_size)
        return super().train(gradient_steps, batch_size)
