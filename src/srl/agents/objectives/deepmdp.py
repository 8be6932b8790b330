"""DeepMDP (Gelada et al. 2019): a latent transition model and a reward model trained through the encoder.

    (mu, sigma) = P(z, a_t),  z' = sg z(s_{t+1})
    L_T = mean[ 1/2 ((mu - z') / sigma)^2 + log sigma ]           a diagonal Gaussian's NLL, less its constant
    L_R = (R(z, a_t) - r_t)^2
    L   = coef (L_T + L_R)

These are the losses of the DeepMDP agent in deep_bisim4control (facebookresearch/deep_bisim4control,
agent/deepmdp_agent.py, ``update_transition_reward_model``: a probabilistic model, a reward decoder on
[z, a], weight 1, one encoder step after the critic's with an Adam of its own), as Luo et al. 2025 run it
(Rayluo-mila/understanding-metric-learning, agents/deepmdp_agent.py, cfgs/agent_configs.yaml ``deepmdp``: no
pixel decoder). The paper's W1 losses with a Lipschitz penalty are not what these codes train, so not here.
"""

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from srl.agents.objectives.base import ENCODER_STEPS, Objective
from srl.agents.objectives.latents import LATENTS, LatentSpace
from srl.agents.registry import Method, register
from srl.bisim.metric import gaussian_nll
from srl.nets.latent_model import LatentModel, reward_head
from srl.schema import key

MODELS = ("deterministic", "probabilistic")


@dataclass
class DeepMDPConfig:
    """DeepMDP's keys, from deep_bisim4control's agent and Luo et al.'s ``deepmdp`` settings."""

    coef: float = key(1.0, "weight of the transition and reward losses (rzp_coef)", least=0)
    model: str = key("probabilistic", "the latent model; deterministic trains its mean by 1/2 MSE", choices=MODELS)
    model_hidden_dim: int = key(512, "latent model width", least=1)
    latent: str = key("pretanh", "the representation shaped (see dbc.latent)", choices=LATENTS)
    encoder_step: str = key("after", "its own encoder step after the critic's (deepmdp_agent.py update)",
                            choices=ENCODER_STEPS)


class DeepMDPObjective(Objective):
    name = "deepmdp"
    window = 1
    window_obs = 1

    def __init__(self, cfg, repr_dim, action_dim):
        super().__init__()
        deepmdp = cfg.deepmdp
        self.coef, self.encoder_step = deepmdp.coef, deepmdp.encoder_step
        self.latent = LatentSpace(deepmdp.latent, repr_dim, cfg.feature_dim)
        dim = self.latent.dim
        self.model = LatentModel(dim, action_dim, deepmdp.model_hidden_dim,
                                 probabilistic=deepmdp.model == "probabilistic")
        self.reward_decoder = reward_head(dim + action_dim, 1)

    def loss(self, agent, encoded, batch, step):
        z = self.latent(encoded)
        mu, sigma = (t.float() for t in self.model(z, batch.action))
        next_z = self.latent.frozen(agent, batch.window_obs[:, 0])
        if self.model.probabilistic:
            transition_loss = gaussian_nll(mu, sigma, next_z)
        else:
            transition_loss = 0.5 * (mu - next_z).pow(2).mean()
        predicted = self.reward_decoder(torch.cat([z, batch.action.float()], dim=-1)).float().squeeze(-1)
        reward_loss = F.mse_loss(predicted, batch.window_reward[:, 0])
        metrics = {"deepmdp_transition_loss": transition_loss.detach(), "deepmdp_reward_loss": reward_loss.detach(),
                   "model_error": (mu - next_z).detach().pow(2).sum(-1).mean(), **self.latent.saturation(encoded)}
        return self.coef * (transition_loss + reward_loss), metrics


register(Method(name="deepmdp", section=DeepMDPConfig, diagnostic="deepmdp_transition_loss", compiles=False,
                summary="a latent transition model and a reward model trained through the encoder "
                        "(Gelada et al. 2019)",
                objectives=lambda cfg, repr_dim, action_dim: [DeepMDPObjective(cfg, repr_dim, action_dim)]))
