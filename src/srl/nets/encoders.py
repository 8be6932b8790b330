"""Encoders E_omega: observation -> representation h (DrQ-v2's conv net, or an MLP for state vectors)."""

import torch
import torch.nn as nn

from srl.nets.fused_conv import conv_relu, probe_fused_conv
from srl.nets.init import weight_init


class PixelEncoder(nn.Module):
    """4 convs of 32 channels, 3x3, strides 2,1,1,1, ReLU after each: (k*3)x84x84 -> 32x35x35 = 39200.

    Speed, with the same numbers: on the CPU each conv and its ReLU run as one oneDNN primitive (ReLU as a
    post-op, see :func:`conv_relu`), elsewhere the ReLU works in place on the fresh conv output; and the
    frames go channels-last while still uint8, then are converted and scaled in place: the same values as
    ``(obs.float() / 255 - 0.5).contiguous(memory_format=channels_last)`` with two fewer float copies.
    """

    def __init__(self, obs_shape, channels_last=True):
        super().__init__()
        self.channels_last = channels_last
        self.convnet = nn.Sequential(
            nn.Conv2d(obs_shape[0], 32, 3, stride=2), nn.ReLU(inplace=True),
            nn.Conv2d(32, 32, 3, stride=1), nn.ReLU(inplace=True),
            nn.Conv2d(32, 32, 3, stride=1), nn.ReLU(inplace=True),
            nn.Conv2d(32, 32, 3, stride=1), nn.ReLU(inplace=True),
        )
        with torch.no_grad():
            self.repr_dim = self.convnet(torch.zeros(1, *obs_shape)).numel()
        self.apply(weight_init)
        if channels_last:
            self.to(memory_format=torch.channels_last)
        probe_fused_conv()  # probe now, outside any autocast or no_grad region of the caller

    def forward(self, obs):
        h = self.normalize(obs)
        for i in range(0, len(self.convnet), 2):  # (Conv2d, ReLU) pairs
            h = conv_relu(self.convnet[i], h)
        # Flatten in (H, W, C) order whatever the memory format: free for channels-last tensors, and the
        # same function either way.
        return h.permute(0, 2, 3, 1).reshape(h.shape[0], -1)

    def normalize(self, obs):
        """uint8 frames -> float32 in [-0.5, 0.5]: ``obs / 255 - 0.5``, in the convs' memory format."""
        if obs.dtype == torch.float32 or obs.requires_grad:
            x = obs.float() / 255.0 - 0.5  # never write into the caller's tensor
            return x.contiguous(memory_format=torch.channels_last) if self.channels_last else x
        memory_format = torch.channels_last if self.channels_last else torch.contiguous_format
        # Transpose as uint8 (4x fewer bytes), convert, then scale in place: a fresh tensor, never `obs`.
        return obs.contiguous(memory_format=memory_format).float().div_(255.0).sub_(0.5)


class StateEncoder(nn.Module):
    """Two ReLU layers on the (stacked) state vector, so objectives have a representation to shape."""

    def __init__(self, obs_shape, hidden_dim=256):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(obs_shape[0], hidden_dim), nn.ReLU(),
                                 nn.Linear(hidden_dim, hidden_dim), nn.ReLU())
        self.repr_dim = hidden_dim
        self.apply(weight_init)

    def forward(self, obs):
        return self.net(obs.float())


def make_encoder(obs_shape, obs_dtype, channels_last=True):
    if obs_dtype == torch.uint8 and len(obs_shape) == 3:
        return PixelEncoder(obs_shape, channels_last=channels_last)
    return StateEncoder(obs_shape)
