"""RAP (Chen and Pan 2022), the reward-aware robust behavioural metric, on the backbone.

For pairs (i, j = perm[i]), z the online latent with gradient:

    (mu, sigma) = P(sg z, a_t)                                     the latent model's next-state Gaussians
    T_ij        = mean_d sqrt((mu_i - mu_j)^2 + (sigma_i - sigma_j)^2)
    (m, s)      = R_s(z),  s in (1e-4, 1);  v = sg s^2             a state reward model and its variance
    U_ij        = ||z_i||^2 + ||z_j||^2 + beta theta(z_i, z_j)      MICo's form, beta 1e-6
    L_RAP       = mean Huber( (U_ij - gamma T_ij)^2 - ((r_i - r_j)^2 - v_i - v_j) )
    L_Rs        = 1/2 mean[ 1/2 ((m - r) / s)^2 + log s ]
    L_model     = mean[ 1/2 ((mu' - z') / sigma')^2 + log sigma' ] + (R(mu' + sigma' xi) - r)^2,
                  (mu', sigma') = P(z, a_t), z' = sg z(s_{t+1})
    L           = coef L_RAP + state_reward_coef L_Rs + model_coef L_model

The square target compares squared distances with the reward gap's square less the noise the state reward
model expects in it, which is what makes the metric robust to reward noise. Traced to RAP's code
(jianda-chen/RAP_distance, agent/rap.py: ``StateRewardDecoder``, ``mico_angular`` with beta 1e-6 and no 1/2,
the square target, the model losses at weight 1e-4, one encoder step after the critic's) and to Luo et al.
2025's ``rap`` (Rayluo-mila/understanding-metric-learning, cfgs/agent_configs.yaml and agents/rap_agent_sac.py:
mico_beta 1e-6, rzp_coef 1e-4, state_reward_decoder_loss_coef 0.5, bisim_coef 0.5). Luo et al. also raise the
learning rates to 5e-4 and the latent to 100 dimensions: backbone keys here (``lr``, ``feature_dim``), left at
the backbone's so that every method shares it.
"""

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from srl.agents.objectives.base import ENCODER_STEPS, Objective
from srl.agents.objectives.latents import LATENTS, LatentSpace
from srl.agents.registry import Method, register
from srl.bisim.metric import gaussian_nll, mico_distance, pair_permutation, w2_per_dimension
from srl.nets.latent_model import LatentModel, reward_head
from srl.schema import key

REWARD_SIGMA_MIN, REWARD_SIGMA_MAX = 1e-4, 1.0  # the state reward model's std (rap.py StateRewardDecoder)


@dataclass
class RAPConfig:
    """RAP's keys, from rap.py and Luo et al.'s ``rap`` settings."""

    coef: float = key(0.5, "weight of the RAP loss (bisim_coef)", least=0)
    beta: float = key(1e-6, "weight of the angular term in U (rap.py mico_angular)", least=0)
    state_reward_coef: float = key(0.5, "weight of the state reward model's loss", least=0)
    model_coef: float = key(1e-4, "weight of the latent model's and reward decoder's losses (rzp_coef)", least=0)
    model_hidden_dim: int = key(512, "latent model width", least=1)
    latent: str = key("pretanh", "the representation shaped (see dbc.latent)", choices=LATENTS)
    encoder_step: str = key("after", "its own encoder step after the critic's (rap.py update)", choices=ENCODER_STEPS)


class RAPObjective(Objective):
    name = "rap"
    window = 1
    window_obs = 1

    def __init__(self, cfg, repr_dim, action_dim):
        super().__init__()
        rap = cfg.rap
        self.coef, self.beta, self.gamma = rap.coef, rap.beta, cfg.discount
        self.state_reward_coef, self.model_coef, self.encoder_step = rap.state_reward_coef, rap.model_coef, rap.encoder_step
        self.latent = LatentSpace(rap.latent, repr_dim, cfg.feature_dim)
        dim = self.latent.dim
        self.model = LatentModel(dim, action_dim, rap.model_hidden_dim, probabilistic=True)
        self.reward_decoder = reward_head(dim, 1)
        self.state_reward = reward_head(dim, 2)

    def state_reward_model(self, z):
        """(m, s) of R_s(z): the reward's mean and std, s squashed into (1e-4, 1)."""
        mean, raw = self.state_reward(z).float().unbind(-1)
        return mean, REWARD_SIGMA_MIN + (REWARD_SIGMA_MAX - REWARD_SIGMA_MIN) * torch.sigmoid(raw)

    def loss(self, agent, encoded, batch, step):
        z = self.latent(encoded)
        reward = batch.window_reward[:, 0]
        perm = pair_permutation(z.shape[0], device=z.device)
        with torch.no_grad():
            mu, sigma = (t.float() for t in self.model(z, batch.action))
            transition = w2_per_dimension(mu, sigma, mu[perm], sigma[perm]).mean(-1)
        mean, std = self.state_reward_model(z)
        state_reward_loss = 0.5 * (0.5 * ((mean - reward) / std).pow(2) + std.log()).mean()
        variance = std.detach().pow(2)
        distance = mico_distance(z, z[perm], self.beta, norm_weight=1.0)
        noisy_gap = (reward - reward[perm]).pow(2) - variance - variance[perm]
        rap_loss = F.smooth_l1_loss((distance - self.gamma * transition).pow(2), noisy_gap)
        model_loss, reward_loss = self.model_losses(agent, z, batch, reward)
        metrics = {"rap_loss": rap_loss.detach(), "rap_distance": distance.detach().mean(),
                   "rap_transition": transition.mean(), "rap_reward_gap": noisy_gap.mean(),
                   "rap_reward_std": std.detach().mean(), "rap_state_reward_loss": state_reward_loss.detach(),
                   "rap_model_loss": model_loss.detach(), "rap_reward_loss": reward_loss.detach(),
                   **self.latent.saturation(encoded)}
        total = self.coef * rap_loss + self.state_reward_coef * state_reward_loss
        return total + self.model_coef * (model_loss + reward_loss), metrics

    def model_losses(self, agent, z, batch, reward):
        """The latent model's NLL of sg z(s_{t+1}) and the reward decoder's error on a sample of its prediction."""
        mu, sigma = (t.float() for t in self.model(z, batch.action))
        model_loss = gaussian_nll(mu, sigma, self.latent.frozen(agent, batch.window_obs[:, 0]))
        predicted = mu + sigma * torch.randn_like(sigma)
        return model_loss, F.mse_loss(self.reward_decoder(predicted).float().squeeze(-1), reward)


register(Method(name="rap", section=RAPConfig, diagnostic="rap_loss", compiles=False,
                summary="a reward-aware metric whose squared distances match squared reward gaps less a state "
                        "reward model's variance (Chen and Pan 2022)",
                objectives=lambda cfg, repr_dim, action_dim: [RAPObjective(cfg, repr_dim, action_dim)]))
