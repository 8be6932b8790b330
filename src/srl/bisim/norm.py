"""Kemertas & Aumentado-Armstrong (2021)'s additions to DBC (docs/methods/kemertas.md).

    M      = c_R / (2 (1 - c_T))                      radius of the ball every embedding can live in
    phi   <- phi / max(1, ||phi||_2 / M)               radial projection (embeddings and predicted means)
    r_int  = 1/2 min( mean_d (mu(phi(s), a)_d - phi(s')_d)^2, r_max )     intrinsic reward, added as w r_int
    L_ID   = w mean_b ||a - g([phi(s), phi(s')])||_1 / |A|                  inverse-dynamics regulariser

Why the radius: with rewards in [0, 1] the bisimulation metric's diameter is at most c_R / (1 - c_T), so
embeddings that realise it fit in a ball of half that. The Kemertas objective (``agents/objectives/kemertas.py``)
uses the projection, the SAC backbone's normed encoder too; the intrinsic reward and inverse dynamics are open to
every objective with a latent model (``agents/objectives/extras.py``).
"""

import torch
import torch.nn as nn


def max_norm(c_r=1.0, c_t=0.99):
    """Kemertas' ball radius (code: 0.5 c_R / (1 - c_T)); 50 at the defaults."""
    if not 0 <= c_t < 1:
        raise ValueError(f"c_T={c_t} must lie in [0, 1) for a finite radius")
    return 0.5 * c_r / (1.0 - c_t)


def project_to_ball(z, radius):
    """Rows of z scaled onto the ball of ``radius`` where they lie outside it; rows inside are unchanged."""
    norms = z.norm(dim=-1, keepdim=True)
    return z / torch.clamp(norms / radius, min=1.0)


IR_ORDERS = ("clip_then_half", "half_then_clip")


@torch.no_grad()
def intrinsic_reward(predicted_next, next_latent, clip=0.1, order="clip_then_half"):
    """The forward model's error as a curiosity bonus, per row, before its weight: their compute_curiosity_reward
    clips the mean squared error at ``clip`` and then halves it (``0.5 * mse.clamp(max=IR_max)``, so at most
    clip / 2); ``half_then_clip`` is the order this code had before, capped at ``clip``."""
    mse = (predicted_next - next_latent).pow(2).mean(-1)
    if order == "clip_then_half":
        return 0.5 * mse.clamp(max=clip)
    if order == "half_then_clip":
        return (0.5 * mse).clamp(max=clip)
    raise ValueError(f"order={order!r} is not one of {', '.join(IR_ORDERS)}")


class InverseDynamics(nn.Module):
    """g([phi(s), phi(s')]) -> a: Linear(2 d, 256) ELU Linear(256, 128) ELU Linear(128, |A|)."""

    def __init__(self, latent_dim, action_dim):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(2 * latent_dim, 256), nn.ELU(), nn.Linear(256, 128), nn.ELU(),
                                 nn.Linear(128, action_dim))

    def loss(self, latent, next_latent, action):
        """L1 between the taken and the predicted action, averaged over batch and action dimensions."""
        return (action - self.net(torch.cat([latent, next_latent], -1))).abs().mean()
