"""Kemertas & Aumentado-Armstrong (2021): DBC's objective, generalised and constrained (docs/methods/kemertas.md).

On top of DBC's losses (srl/agents/objectives/dbc.py), with M = c_R / (2 (1 - c_T)) and proj(x) = x / max(1, ||x|| / M):

    z = proj(z(s_t)),  mu = proj(mu(z, a_t)),  z' = proj(sg z(s_{t+1}))           (max_norm=true, "normed")
    target = c_R d_r(r_i, r_j) + c_T d_P(P_i, P_j)                                   (DBC: c_R = 1, c_T = gamma)
    d_P    = sqrt(||mu_i - mu_j||_p^2 + ||sigma_i - sigma_j||_p^2)   for distance l1 (p = 1) or l2 (p = 2);
             smoothL1(mu_i, mu_j) (+ smoothL1(sigma_i, sigma_j)) per dimension for huber_elementwise
             ("huber", their default; DBC's sqrt form differs from it)
    L      = coef L_bisim + L_T + L_R + w_ID mean |a_t - g([z, z(s_{t+1})])|        (ID: gradient through both z)
    r     <- r + w_IR min(1/2 mean_d (mu(z(s), a) - z(s'))_d^2, r_max)              before storage, every step

On the SAC backbone the projection is part of the encoder, as in their code, so critic, actor and targets
see the projected embedding. On the DrQ-v2 backbone it applies to the objective's latent only: by default the
critic trunk before its tanh (their encoder, DBC's, ends in LN(Linear(h)) with no tanh), which the ball can
bound; ``kemertas_outside_ball`` logs the fraction of the batch it moved. The tanh trunk's latent has a norm
of at most sqrt(feature_dim) (7.1), inside any radius from 7.1 up (50 at the defaults), so that combination is
refused rather than left a silent no-op. Like DBC, their encoder steps a second time, after the critic
(``kemertas.encoder_step=after``; RobustBisimulation agent/bisim_agent.py ``update``). Their inverse-dynamics model keeps its own Adam setting
(lr 1e-4, weight decay 1e-5) as a parameter group of the objectives' optimiser.
Not reproduced: the projection of the probabilistic model's samples (only its mean is projected), their
psi-encoder and annealing variants of the intrinsic reward (off in their runs), and the broken
``normalize_by_mu_bd`` path of their train.py (docs/decisions.md#d36).
"""

from dataclasses import dataclass
from typing import Optional

import torch
import torch.nn.functional as F

from srl.agents.objectives.base import ENCODER_STEPS
from srl.agents.objectives.dbc import DBCConfig, DBCObjective, MODELS
from srl.agents.objectives.latents import LATENTS
from srl.agents.registry import Method, register
from srl.errors import UserError
from srl.schema import key
from srl.bisim.norm import InverseDynamics, intrinsic_reward, max_norm, project_to_ball
from srl.bisim.metric import w2_diagonal_gaussian


@dataclass
class KemertasConfig(DBCConfig):
    """Their keys on top of DBC's (the same names), defaults from RobustBisimulation."""

    latent: str = key("pretanh", "the representation shaped; pretanh is their encoder's output, DBC's, no tanh "
                      "(encoder.py)", choices=LATENTS)
    encoder_step: str = key("after", "their second encoder step, after the critic's (agent/bisim_agent.py, update)",
                            choices=ENCODER_STEPS)
    model: str = key("deterministic", "their default transition model", choices=MODELS)
    c_r: float = key(1.0, "c_R, the weight of the reward distance in the target", least=0)
    c_t: Optional[float] = key(None, "c_T, the weight of the transition distance; null = the discount (DBC's)")
    max_norm: bool = key(False, "project embeddings and predicted means onto the ball of radius c_R / (2 (1 - c_T)) "
                         "(their normed variant)")
    ir_weight: float = key(0.0, "w_IR of the forward-model intrinsic reward (their gym presets: 2.0 cartpole, "
                           "0.1 pendulum)", least=0)
    ir_max: float = key(0.1, "the intrinsic reward's clip", least=0)
    id_weight: float = key(0.0, "weight of the inverse-dynamics regulariser (1.0 cartpole, 0.1 pendulum)", least=0)


def check(cfg):
    """c_T must leave a finite ball, and the ball must be able to bind on the DrQ-v2 backbone's latent."""
    kem = cfg.kemertas
    c_t = cfg.discount if kem.c_t is None else kem.c_t
    if not 0 <= c_t < 1:
        raise UserError(f"kemertas.c_t={c_t} must lie in [0, 1) (the ball's radius is c_R / (2 (1 - c_T)))")
    if cfg.agent.name != "kemertas" or not kem.max_norm or cfg.backbone.name != "drqv2":
        return
    radius = max_norm(kem.c_r, c_t)
    reach = cfg.feature_dim ** 0.5  # a tanh latent's norm is at most sqrt(feature_dim)
    if kem.latent in ("trunk", "head") and radius >= reach:
        raise UserError(f"kemertas.max_norm=true projects onto a ball of radius {radius:g}, which the tanh latent "
                        f"kemertas.latent={kem.latent} (norm at most sqrt(feature_dim) = {reach:.2f}) never leaves: "
                        "use kemertas.latent=pretanh (the default) or encoder, or kemertas.max_norm=false")


def encoder_radius(cfg):
    """On the SAC backbone their normed encoder projects onto the ball itself."""
    kem = cfg.kemertas
    return max_norm(kem.c_r, cfg.discount if kem.c_t is None else kem.c_t) if kem.max_norm else None


class KemertasObjective(DBCObjective):
    name = "kemertas"

    def __init__(self, cfg, repr_dim, action_dim):
        kem = cfg.kemertas
        super().__init__(cfg, repr_dim, action_dim, section=kem)
        self.c_r = kem.c_r
        self.c_t = cfg.discount if kem.c_t is None else kem.c_t
        self.radius = max_norm(self.c_r, self.c_t) if kem.max_norm else None
        self.ir_weight, self.ir_max, self.id_weight = kem.ir_weight, kem.ir_max, kem.id_weight
        self.gives_reward_bonus = self.ir_weight > 0
        self.inverse = InverseDynamics(self.latent.dim, action_dim) if self.id_weight > 0 else None

    def param_groups(self, lr):
        """Their inverse-dynamics model has its own Adam setting (lr 1e-4, weight decay 1e-5, their agent/bisim_agent.py)."""
        if self.inverse is None:
            return super().param_groups(lr)
        inverse = set(self.inverse.parameters())
        rest = [p for p in self.parameters() if p.requires_grad and p not in inverse]
        return [{"params": rest}, {"params": list(self.inverse.parameters()), "lr": 1e-4, "weight_decay": 1e-5}]

    def project(self, x):
        return x if self.radius is None else project_to_ball(x, self.radius)

    # --- DBC's hooks, constrained ---
    def embed(self, encoded):
        return self.project(super().embed(encoded))

    def outside_ball(self, encoded):
        """The fraction of the batch's latents the projection moves (the constraint binding), as a metric."""
        if self.radius is None:
            return {}
        with torch.no_grad():
            return {"kemertas_outside_ball": (super().embed(encoded).norm(dim=-1) > self.radius).float().mean()}

    def predict(self, z, action):
        mu, sigma = super().predict(z, action)
        return self.project(mu), sigma

    def next_latent(self, agent, obs):
        return self.project(super().next_latent(agent, obs))

    def transition_distance(self, mu, sigma, perm):
        if self.distance == "huber_elementwise":  # their code: smooth-L1 of the means (+ of the stds), per dimension
            distance = F.smooth_l1_loss(mu, mu[perm], reduction="none")
            if self.model.probabilistic:
                distance = distance + F.smooth_l1_loss(sigma, sigma[perm], reduction="none")
            return distance
        if self.distance == "l1":
            return ((mu - mu[perm]).abs().sum(-1).pow(2) + (sigma - sigma[perm]).abs().sum(-1).pow(2)).sqrt()
        if self.distance == "l2":
            return w2_diagonal_gaussian(mu, sigma, mu[perm], sigma[perm])
        raise ValueError(f"kemertas.distance={self.distance} is not one of huber_elementwise, l1, l2")

    # --- their additions ---
    def loss(self, agent, encoded, batch, step):
        loss, metrics = super().loss(agent, encoded, batch, step)
        metrics["kemertas_loss"] = metrics.pop("dbc_loss")
        metrics.update(self.outside_ball(encoded))
        if self.inverse is not None:
            z = self.embed(encoded)
            next_z = self.project(self.latent.encode(agent, batch.window_obs[:, 0]).float())
            inverse_loss = self.inverse.loss(z, next_z, batch.action)
            loss = loss + self.id_weight * inverse_loss
            metrics["kemertas_inverse_loss"] = inverse_loss.detach()
        return loss, metrics

    @torch.no_grad()
    def reward_bonus(self, agent, obs, action, next_obs):
        obs, next_obs = (torch.as_tensor(o, device=agent.device).unsqueeze(0) for o in (obs, next_obs))
        action = torch.as_tensor(action, dtype=torch.float32, device=agent.device).unsqueeze(0)
        z = self.project(self.latent.frozen(agent, obs, augment=False))
        next_z = self.project(self.latent.frozen(agent, next_obs, augment=False))
        mu, _ = self.predict(z, action)
        return self.ir_weight * float(intrinsic_reward(mu, next_z, self.ir_max))


register(Method(name="kemertas", section=KemertasConfig, diagnostic="kemertas_loss", check=check,
                summary="DBC with c_R/c_T weights, a norm constraint, an intrinsic reward and inverse dynamics "
                        "(Kemertas & Aumentado-Armstrong 2021)",
                objectives=lambda cfg, repr_dim, action_dim: [KemertasObjective(cfg, repr_dim, action_dim)],
                encoder_radius=encoder_radius, absent_means={"encoder_step": "summed"}))
