"""The plug-in point of the backbone: representation objectives.

An objective adds a loss to the encoder's update. It sees the augmented batch, the encoder output and
the critic trunk's output on it (both with gradient, computed once per update and shared with the critic
loss), and the agent (for its encoder and trunk under no_grad). It owns whatever parameters it needs; the
agent gives them one Adam optimiser and steps it with the encoder's, after one backward of the sum.

``window`` asks the replay buffer for that many future actions and rewards (SRL's T-step target, DBC's
one-step model); ``window_obs`` for the stacked observations of the first that many of those steps.
"""

import abc
from dataclasses import dataclass

import torch
import torch.nn as nn


@dataclass
class Encoded:
    h: torch.Tensor  # E_omega(aug s_t), with gradient
    trunk: torch.Tensor  # the critic's trunk (Linear -> LayerNorm -> tanh) on h, with gradient


class Objective(nn.Module, metaclass=abc.ABCMeta):
    name = "objective"
    window = 0
    window_obs = 0

    gives_reward_bonus = False  # True: the trainer adds reward_bonus to each reward before storing it

    @abc.abstractmethod
    def loss(self, agent, encoded, batch, step):
        """Return ``(scalar loss to add to the critic loss, metrics dict of detached scalars)``."""

    def param_groups(self, lr):
        """Adam parameter groups of this objective: by default all its trainable parameters at ``lr``."""
        return [{"params": [p for p in self.parameters() if p.requires_grad]}]

    def reward_bonus(self, agent, obs, action, next_obs):
        """An intrinsic reward for one transition (stacked observations of one env step), as a float."""
        return 0.0
