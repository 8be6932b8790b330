"""The plug-in point of the backbone: representation objectives.

An objective adds a loss to the encoder's update. It sees the augmented batch, the encoder output ``h``
(with gradient) and the agent (for its critic trunk, its encoder under no_grad, ...). It owns whatever
parameters it needs; the agent gives them one Adam optimiser and steps it with the encoder's.
``window`` asks the replay buffer for that many future steps (SRL's T-step target, DBC's 1-step model).
"""

import abc

import torch.nn as nn


class Objective(nn.Module, metaclass=abc.ABCMeta):
    name = "objective"
    window = 0

    @abc.abstractmethod
    def loss(self, agent, h, batch, step):
        """Return ``(scalar loss to add to the critic loss, metrics dict of detached scalars)``."""
