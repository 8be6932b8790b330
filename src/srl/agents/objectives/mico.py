"""MICo (Castro et al. 2021), the matching loss of its diffuse metric, on the backbone.

For every ordered pair (i, j) of the batch, phi the online latent and phi_bar the target encoder's:

    U(x, y)   = 1/2 (||x||^2 + ||y||^2) + beta theta(x, y)          theta = the angle between x and y
    online_ij = U(phi(s_i), phi_bar(s_j))
    target_ij = |r_i - r_j| + gamma U(phi_bar(s'_i), phi_bar(s'_j))   r = r_t, s' = s_{t+1}, no gradient
    L_MICo    = coef mean Huber(online_ij - target_ij)

Traced to MICo's code (google-research/google-research, mico/atari/metric_utils.py: ``representation_distances``
with its 1/2 and beta 0.1, every pair of the batch, the online representation against the target network's,
Huber) and to Luo et al. 2025's benchmark of it on SAC (Rayluo-mila/understanding-metric-learning,
agents/mico_agent_sac.py with cfgs/agent_configs.yaml ``mico``: the target encoder, Huber, bisim_coef 0.5 as
``coef``, no reward or transition model). Luo et al. pair each state with one random other and drop the 1/2:
``mico.pairs=permutation mico.norm_weight=1``. MICo adds its loss to the TD loss, so the encoder step is the
critic's (``summed``).
"""

from dataclasses import dataclass

import torch.nn.functional as F

from srl.agents.objectives.base import ENCODER_STEPS, Objective
from srl.agents.objectives.latents import LATENTS, LatentSpace, TargetLatent
from srl.agents.registry import Method, register
from srl.bisim.metric import all_pairs, angular_distance, mico_distance, pair_permutation
from srl.schema import key

PAIRS = ("all", "permutation")


@dataclass
class MICoConfig:
    """MICo's keys, from metric_utils.py and Luo et al.'s ``mico`` settings."""

    coef: float = key(0.5, "weight of the MICo loss (Luo et al.'s bisim_coef)", least=0)
    beta: float = key(0.1, "weight of the angular term theta in U (metric_utils.py)", least=0)
    norm_weight: float = key(0.5, "weight of ||x||^2 + ||y||^2 in U: MICo's 1/2; Luo et al.'s code has 1", least=0)
    pairs: str = key("all", "all: every ordered pair of the batch (MICo); permutation: one random partner each "
                     "(Luo et al.)", choices=PAIRS)
    latent: str = key("pretanh", "the representation shaped (see dbc.latent)", choices=LATENTS)
    target_tau: float = key(0.01, "EMA rate of the target encoder on the DrQ-v2 backbone, DrQ-v2's critic_target_tau "
                            "(the SAC backbone's own target encoder moves at sac.encoder_tau)", above=0, most=1)
    encoder_step: str = key("summed", "with the critic's, as MICo adds its loss to the TD loss", choices=ENCODER_STEPS)
    target_current: bool = key(True, "phi_bar(s_j) of the current states through the target encoder (MICo); false: "
                               "sg of the online latent, one encoder pass less (the next states keep the target)")


class MICoObjective(Objective):
    name = "mico"
    window = 1  # the immediate reward r_t
    window_obs = 1  # s_{t+1}

    def __init__(self, cfg, repr_dim):
        super().__init__()
        mico = cfg.mico
        self.coef, self.beta, self.norm_weight, self.pairs = mico.coef, mico.beta, mico.norm_weight, mico.pairs
        self.gamma, self.encoder_step, self.target_current = cfg.discount, mico.encoder_step, mico.target_current
        self.latent = LatentSpace(mico.latent, repr_dim, cfg.feature_dim)
        self.target = TargetLatent(self.latent, mico.target_tau)

    def attach(self, agent):
        self.target.attach(agent)

    def loss(self, agent, encoded, batch, step):
        self.target.step(agent)
        z = self.latent(encoded)
        # batch.obs is already shifted
        z_bar = self.target(agent, batch.obs, augment=False) if self.target_current else z.detach()
        next_bar = self.target(agent, batch.window_obs[:, 0])
        reward = batch.window_reward[:, 0]
        if self.pairs == "all":
            z_i, z_j = all_pairs(z, z_bar)
            next_i, next_j = all_pairs(next_bar)
            r_i, r_j = all_pairs(reward)
        else:
            perm = pair_permutation(z.shape[0], device=z.device)
            z_i, z_j, next_i, next_j, r_i, r_j = z, z_bar[perm], next_bar, next_bar[perm], reward, reward[perm]
        online = mico_distance(z_i, z_j, self.beta, self.norm_weight)
        target = (r_i - r_j).abs() + self.gamma * mico_distance(next_i, next_j, self.beta, self.norm_weight)
        loss = F.smooth_l1_loss(online, target)
        metrics = {"mico_loss": loss.detach(), "mico_distance": online.detach().mean(), "mico_target": target.mean(),
                   "mico_angle": angular_distance(z_i, z_j).detach().mean(),
                   "latent_norm": z.detach().norm(dim=-1).mean(), **self.latent.saturation(encoded)}
        return self.coef * loss, metrics


register(Method(name="mico", section=MICoConfig, diagnostic="mico_loss", compiles=False,
                summary="MICo's diffuse metric, norms plus an angle, matched to reward gaps and target-encoder "
                        "next-state distances (Castro et al. 2021)",
                objectives=lambda cfg, repr_dim, action_dim: [MICoObjective(cfg, repr_dim)]))
