"""Kemertas & Aumentado-Armstrong (2021): DBC's objective, generalised and constrained (docs/methods/kemertas.md).

On top of DBC's losses (srl/agents/objectives/dbc.py), with M = c_R / (2 (1 - c_T)) and proj(x) = x / max(1, ||x|| / M):

    z = proj(z(s_t)),  mu = proj(mu(z, a_t)),  z' = proj(sg z(s_{t+1}))           (max_norm=true, "normed")
    target = c_R d_r(r_i, r_j) + c_T d_P(P_i, P_j)                                   (DBC: c_R = 1, c_T = gamma)
    d_P    = sqrt(||mu_i - mu_j||_p^2 + ||sigma_i - sigma_j||_p^2)   for distance l1 (p = 1) or l2 (p = 2);
             smoothL1(mu_i, mu_j) (+ smoothL1(sigma_i, sigma_j)) per dimension for huber_elementwise
             ("huber", their default; DBC's sqrt form differs from it)
    L      = coef L_bisim + L_T + L_R

with their intrinsic reward and inverse dynamics on top (``extras.*``, srl/agents/objectives/extras.py), on by
default for this method where the task preset gives their weights (the gym tasks), and open to srl and dbc too.

On the SAC backbone the projection is part of the encoder, as in their code, so critic, actor and targets
see the projected embedding. On the DrQ-v2 backbone it applies to the objective's latent only: by default the
critic trunk before its tanh (their encoder, DBC's, ends in LN(Linear(h)) with no tanh), which the ball can
bound; ``kemertas_outside_ball`` logs the fraction of the batch it moved. The tanh trunk's latent has a norm
of at most sqrt(feature_dim) (7.1), inside any radius from 7.1 up (50 at the defaults), so that combination is
refused rather than left a silent no-op. Like DBC, their encoder steps a second time, after the critic
(``kemertas.encoder_step=after``; RobustBisimulation agent/bisim_agent.py ``update``).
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
from srl.bisim.norm import max_norm, project_to_ball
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

    def embed_obs(self, agent, obs, augment=True):
        return self.project(super().embed_obs(agent, obs, augment))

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

    def loss(self, agent, encoded, batch, step):
        loss, metrics = super().loss(agent, encoded, batch, step)
        metrics["kemertas_loss"] = metrics.pop("dbc_loss")
        metrics.update(self.outside_ball(encoded))
        return loss, metrics


register(Method(name="kemertas", section=KemertasConfig, diagnostic="kemertas_loss", check=check,
                summary="DBC with c_R/c_T weights, a norm constraint, an intrinsic reward and inverse dynamics "
                        "(Kemertas & Aumentado-Armstrong 2021)",
                objectives=lambda cfg, repr_dim, action_dim: [KemertasObjective(cfg, repr_dim, action_dim)],
                encoder_radius=encoder_radius, takes_extras=True, extras_default=True,
                absent_means={"encoder_step": "summed"}))
