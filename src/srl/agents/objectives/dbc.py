"""DBC (Zhang et al. 2021), its bisimulation objective on the DrQ-v2 backbone (docs/methods/dbc.md; docs/decisions.md#d32).

Per update, with pairs (i, j = perm[i]), immediate rewards r (not the n-step return) and z with gradient:

    (mu, sigma) = P(z, a_t);  z' = sg(z(s_{t+1}))
    L_T = mean[ 1/2 ((mu - z') / sigma)^2 + log sigma ]        (sigma = 1 for a deterministic model: 1/2 MSE)
    L_R = (R(mu + sigma xi) - r)^2
    L_bisim = mean( d(z_i, z_j) - rho(r_i - r_j) - gamma W2(P(.|sg z_i, a_i), P(.|sg z_j, a_j)) )^2
                                                            (rho: smooth-L1 by default, |.| with dbc.distance=l1 or l2)
    L = coef L_bisim + L_T + L_R                                (all three train the encoder, as in DBC)

DBC's distances are element-wise smooth-L1 (B x 50) with the per-dimension W2 sqrt((mu_i - mu_j)^2 +
(sigma_i - sigma_j)^2); ``dbc.distance=l1`` gives the paper's ||z_i - z_j||_1 with the closed-form W2.

Defaults from DBC's code (facebookresearch/deep_bisim4control): z is its encoder's output, LN(Linear(h)) with
no tanh (encoder.py), here the critic trunk before its tanh (``dbc.latent=pretanh``); the encoder steps twice
per update, on the critic loss and then, recomputed with the updated encoder, on these three losses through an
Adam of its own (agent/bisim_agent.py ``update``; ``dbc.encoder_step=after``).
"""

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from srl.agents.objectives.base import ENCODER_STEPS, Objective
from srl.agents.objectives.extras import WithExtras
from srl.agents.objectives.latents import LATENTS, LatentSpace
from srl.agents.objectives.srl import DISTANCES
from srl.agents.registry import Method, register
from srl.bisim.metric import gaussian_nll, latent_distance, pair_permutation, w2_diagonal_gaussian, w2_per_dimension
from srl.nets.latent_model import LatentModel, reward_head
from srl.schema import key

MODELS = ("deterministic", "probabilistic")


@dataclass
class DBCConfig:
    """DBC's keys, defaults from deep_bisim4control."""

    coef: float = key(0.5, "bisim_coef; the transition and reward losses have weight 1", least=0)
    latent: str = key("pretanh", "the representation shaped; pretanh is DBC's embedding, LN(Linear(h)) with no "
                      "tanh (encoder.py)", choices=LATENTS)
    encoder_step: str = key("after", "DBC's second encoder step, after the critic's, with an Adam of its own "
                            "(agent/bisim_agent.py, update)", choices=ENCODER_STEPS)
    distance: str = key("huber_elementwise", "DBC's element-wise smooth-L1; l1 is the paper's form",
                        choices=DISTANCES)
    model: str = key("probabilistic", "transition model: DBC's local runs; deterministic is its code default",
                     choices=MODELS)
    model_hidden_dim: int = key(512, "transition model width", least=1)
    model_batch_size: int = key(0, "rows whose next observation trains the model (0 = all, as DBC)", least=0)


class DBCObjective(WithExtras, Objective):
    name = "dbc"
    window = 1  # the immediate reward r_t
    window_obs = 1  # s_{t+1}, the transition model's target

    def __init__(self, cfg, repr_dim, action_dim, section=None):
        super().__init__()
        dbc = cfg.dbc if section is None else section  # Kemertas et al. reuse these keys from their own section
        self.coef, self.gamma, self.distance = dbc.coef, cfg.discount, dbc.distance
        self.c_r, self.c_t = 1.0, cfg.discount  # the weights of the reward and transition terms of the target
        self.model_rows = dbc.model_batch_size
        self.latent = LatentSpace(dbc.latent, repr_dim, cfg.feature_dim)
        self.encoder_step = dbc.encoder_step
        dim = self.latent.dim
        self.model = LatentModel(dim, action_dim, dbc.model_hidden_dim, probabilistic=dbc.model == "probabilistic")
        self.reward_decoder = reward_head(dim)
        self.attach_extras(cfg, dim, action_dim)  # Kemertas et al.'s IR and ID, off unless extras.* asks

    def loss(self, agent, encoded, batch, step):
        z = self.embed(encoded)
        reward = batch.window_reward[:, :1]
        mu, sigma = self.predict(z, batch.action)
        transition_loss, model_error = self.transition_loss(agent, mu, sigma, batch)
        predicted = mu + sigma * torch.randn_like(sigma)
        reward_loss = F.mse_loss(self.reward_decoder(predicted).float(), reward)
        bisim_loss, metrics = self.bisim_loss(z, reward, mu.detach(), sigma.detach())
        metrics.update({"dbc_transition_loss": transition_loss.detach(), "dbc_reward_loss": reward_loss.detach(),
                        "model_error": model_error, **self.latent.saturation(encoded)})
        return self.coef * bisim_loss + transition_loss + reward_loss, metrics

    def transition_loss(self, agent, mu, sigma, batch):
        rows = min(self.model_rows, mu.shape[0]) or mu.shape[0]
        next_z = self.next_latent(agent, batch.window_obs[:rows, 0])
        mu, sigma = mu[:rows], sigma[:rows]
        if self.model.probabilistic:
            loss = gaussian_nll(mu, sigma, next_z)
        else:
            loss = 0.5 * (mu - next_z).pow(2).mean()
        return loss, (mu - next_z).detach().pow(2).sum(-1).mean()

    def embed(self, encoded):
        """z of the batch, with gradient."""
        return self.latent(encoded)

    def predict(self, z, action):
        """The transition model's (mu, sigma) of the next latent, fp32."""
        return tuple(t.float() for t in self.model(z, action))

    def next_latent(self, agent, obs):
        """The transition model's target sg(z(s_{t+1}))."""
        return self.latent.frozen(agent, obs)

    def embed_obs(self, agent, obs, augment=True):
        """z of other observations, with gradient unless under no_grad (the extras' inverse model and bonus)."""
        return self.latent.encode(agent, obs, augment)

    def bisim_loss(self, z, reward, mu, sigma, perm=None):
        perm = pair_permutation(z.shape[0], device=z.device) if perm is None else perm
        if self.distance == "huber_elementwise":
            reward_diff = F.smooth_l1_loss(reward, reward[perm], reduction="none")  # (B, 1), broadcast
        else:
            reward_diff = (reward - reward[perm]).abs().squeeze(-1)
        target = self.c_r * reward_diff + self.c_t * self.transition_distance(mu, sigma, perm)
        loss = (latent_distance(z, z[perm], self.distance) - target).pow(2).mean()
        with torch.no_grad():
            l2 = latent_distance(z, z[perm], "l2")
        return loss, {"dbc_loss": loss.detach(), "latent_distance": l2.mean(), "bisim_target": target.mean(),
                      "bisim_margin": reward_diff.mean(), "latent_norm": z.detach().norm(dim=-1).mean()}

    def transition_distance(self, mu, sigma, perm):
        """W2 between the pair's predicted next-latent Gaussians: per dimension for the element-wise distance."""
        w2 = w2_per_dimension if self.distance == "huber_elementwise" else w2_diagonal_gaussian
        return w2(mu, sigma, mu[perm], sigma[perm])


register(Method(name="dbc", section=DBCConfig, diagnostic="dbc_loss",
                summary="bisimulation with the reward difference, a probabilistic model and a reward decoder "
                        "(Zhang et al. 2021)",
                objectives=lambda cfg, repr_dim, action_dim: [DBCObjective(cfg, repr_dim, action_dim)],
                takes_extras=True, absent_means={"encoder_step": "summed"}))
