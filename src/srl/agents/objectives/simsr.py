"""SimSR (Zang et al. 2022), simple distance-based state representations, on the backbone.

On L2-normalised latents z = phi(s) / ||phi(s)||, with d(x, y) = 1 - cos(x, y) and every ordered pair (i, j):

    z_bar          = normalised target-encoder latent of s_t
    zhat'          = normalised sample of P(z_bar, a_t) = mu + sigma xi             (no gradient)
    target_ij      = |r_i - r_j| + gamma d(zhat'_i, zhat'_j)
    L_SimSR        = mean Huber(d(z_i, z_j) - target_ij)
    L_T            = mean[ 1/2 ((mu - z') / sigma)^2 + log sigma ],  (mu, sigma) = P(z, a_t), z' = sg normalised phi(s_{t+1})
    L              = coef L_SimSR + model_coef L_T

Traced to SimSR's code (bit1029public/SimSR, simsr_sac.py ``update_encoder`` and ``update_transition_model``: all
pairs, the reward gap plus gamma times the predicted next states' distance, Huber, the target encoder's latent
into the model, the model's loss added with weight 1, one encoder step after the critic's with an Adam of its
own) and to Luo et al. 2025's ``simsr`` (Rayluo-mila/understanding-metric-learning, cfgs/agent_configs.yaml:
l2_norm, a probabilistic model, no reward model). Where they differ this follows Luo et al.: one probabilistic
model (DBC's, ``nets/latent_model.py``) instead of SimSR's ensemble of five, and the cosine distance on the
predictions, which SimSR's code computes as 1 - <x, y> without normalising them. The critic reads the latent
before normalisation on both backbones.
"""

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from srl.agents.objectives.base import ENCODER_STEPS, Objective
from srl.agents.objectives.latents import LATENTS, LatentSpace, TargetLatent
from srl.agents.registry import Method, register
from srl.bisim.metric import all_pairs, cosine_distance, gaussian_nll
from srl.nets.latent_model import LatentModel
from srl.schema import key


@dataclass
class SimSRConfig:
    """SimSR's keys, from simsr_sac.py and Luo et al.'s ``simsr`` settings."""

    coef: float = key(1.0, "weight of the SimSR loss (simsr_sac.py adds it with weight 1)", least=0)
    model_coef: float = key(1.0, "weight of the latent model's loss, which trains the encoder too", least=0)
    model_hidden_dim: int = key(512, "latent model width", least=1)
    latent: str = key("pretanh", "the representation normalised and shaped (see dbc.latent)", choices=LATENTS)
    target_tau: float = key(0.01, "EMA rate of the target encoder on the DrQ-v2 backbone (SAC: sac.encoder_tau)",
                            above=0, most=1)
    encoder_step: str = key("after", "its own encoder step after the critic's (simsr_sac.py update)",
                            choices=ENCODER_STEPS)
    target_model_input: bool = key(True, "the latent model predicts from the target encoder's latent (simsr_sac.py); "
                                   "false: from sg of the online one (Luo et al.), one encoder pass less")


class SimSRObjective(Objective):
    name = "simsr"
    window = 1
    window_obs = 1

    def __init__(self, cfg, repr_dim, action_dim):
        super().__init__()
        simsr = cfg.simsr
        self.coef, self.model_coef, self.gamma = simsr.coef, simsr.model_coef, cfg.discount
        self.encoder_step, self.target_model_input = simsr.encoder_step, simsr.target_model_input
        self.latent = LatentSpace(simsr.latent, repr_dim, cfg.feature_dim)
        self.target = TargetLatent(self.latent, simsr.target_tau)
        self.model = LatentModel(self.latent.dim, action_dim, simsr.model_hidden_dim, probabilistic=True)

    def attach(self, agent):
        self.target.attach(agent)

    def loss(self, agent, encoded, batch, step):
        self.target.step(agent)
        z = F.normalize(self.latent(encoded), dim=-1)
        with torch.no_grad():
            z_bar = F.normalize(self.target(agent, batch.obs, augment=False), dim=-1) if self.target_model_input \
                else z.detach()
            mu_bar, sigma_bar = (t.float() for t in self.model(z_bar, batch.action))
            predicted = F.normalize(mu_bar + sigma_bar * torch.randn_like(sigma_bar), dim=-1)
            next_z = F.normalize(self.latent.frozen(agent, batch.window_obs[:, 0]), dim=-1)
        reward = batch.window_reward[:, 0]
        r_i, r_j = all_pairs(reward)
        target = (r_i - r_j).abs() + self.gamma * cosine_distance(*all_pairs(predicted))
        distance = cosine_distance(*all_pairs(z))
        simsr_loss = F.smooth_l1_loss(distance, target)
        mu, sigma = (t.float() for t in self.model(z, batch.action))
        model_loss = gaussian_nll(mu, sigma, next_z)
        metrics = {"simsr_loss": simsr_loss.detach(), "simsr_distance": distance.detach().mean(),
                   "simsr_target": target.mean(), "simsr_model_loss": model_loss.detach(),
                   **self.latent.saturation(encoded)}
        return self.coef * simsr_loss + self.model_coef * model_loss, metrics


register(Method(name="simsr", section=SimSRConfig, diagnostic="simsr_loss", compiles=False,
                summary="cosine distances of normalised latents matched to reward gaps and a latent model's "
                        "next-state distances (Zang et al. 2022)",
                objectives=lambda cfg, repr_dim, action_dim: [SimSRObjective(cfg, repr_dim, action_dim)]))
