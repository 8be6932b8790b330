"""The noise network f_theta(z_i, z_j) >= 0 of SRL's trainable Gaussian margin eps = mu_c + xi f_theta.

The architecture is not given in the paper (docs/decisions.md#d3): an MLP on the symmetric pair encoding
[|z_i - z_j|, z_i * z_j], so f_theta(z_i, z_j) = f_theta(z_j, z_i) exactly, as a metric term must be, with a
softplus output plus a small floor.
"""

import torch
import torch.nn as nn
import torch.nn.functional as F


class NoiseNetwork(nn.Module):
    def __init__(self, latent_dim, hidden_dim=256, floor=1e-4):
        super().__init__()
        self.floor = floor
        self.net = nn.Sequential(nn.Linear(2 * latent_dim, hidden_dim), nn.ReLU(),
                                 nn.Linear(hidden_dim, hidden_dim), nn.ReLU(), nn.Linear(hidden_dim, 1))

    def forward(self, z_i, z_j):
        pair = torch.cat([(z_i - z_j).abs(), z_i * z_j], dim=-1)
        return F.softplus(self.net(pair)).squeeze(-1) + self.floor
