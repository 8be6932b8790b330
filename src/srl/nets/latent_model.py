"""Latent transition models P_psi(z, a) -> z' (DBC's architecture: Linear -> LayerNorm -> ReLU -> Linear)."""

import torch
import torch.nn as nn

SIGMA_MIN, SIGMA_MAX = 1e-4, 10.0  # DBC's bounds for the probabilistic model's std


def reward_head(dim, outputs=1):
    """DBC's reward decoder (and RAP's, DeepMDP's): Linear(dim, 512) -> LayerNorm -> ReLU -> Linear(512, outputs)."""
    return nn.Sequential(nn.Linear(dim, 512), nn.LayerNorm(512), nn.ReLU(), nn.Linear(512, outputs))


class LatentModel(nn.Module):
    """``forward(z, a) -> (mu, sigma)``; deterministic models return sigma = 0 (then W2 is ||mu_i - mu_j||)."""

    def __init__(self, latent_dim, action_dim, hidden_dim=512, probabilistic=False):
        super().__init__()
        self.probabilistic = probabilistic
        self.trunk = nn.Sequential(nn.Linear(latent_dim + action_dim, hidden_dim), nn.LayerNorm(hidden_dim),
                                   nn.ReLU())
        self.mu = nn.Linear(hidden_dim, latent_dim)
        self.sigma = nn.Linear(hidden_dim, latent_dim) if probabilistic else None

    def forward(self, z, action):
        hidden = self.trunk(torch.cat([z, action], dim=-1))
        mu = self.mu(hidden)
        if self.sigma is None:
            return mu, torch.zeros_like(mu)
        return mu, SIGMA_MIN + (SIGMA_MAX - SIGMA_MIN) * torch.sigmoid(self.sigma(hidden))

    def predict(self, z, action):
        """The mean next latent, for rollouts."""
        return self(z, action)[0]
