"""Which representation a bisimulation objective shapes (docs/decisions.md#d8).

* ``trunk`` (SRL's default): z = trunk_Q(E(s)), the critic's 50-d Linear -> LayerNorm -> tanh; the objective's
  gradient reaches encoder and critic trunk.
* ``pretanh`` (DBC's and Kemertas et al.'s default): the same trunk's LayerNorm output before its tanh,
  LN(W E(s)). It is what DBC's encoder ends in (deep_bisim4control encoder.py, ``PixelEncoder.forward``:
  ``self.ln(self.fc(h))``, no tanh), and DBC's targets (reward gaps plus gamma times model distances) are not
  bounded by the 1.5 per dimension a smooth-L1 between tanh units can reach. On the SAC backbone, whose
  encoder ends in that LayerNorm itself, ``trunk`` and ``pretanh`` are both the encoder's output.
* ``head``: the objective's own Linear -> LayerNorm -> tanh on E(s); the critic trunk is left alone.
* ``encoder``: z = E(s) itself (39200-d on pixels, which makes the latent model large).

An objective that reads the trunk logs ``trunk_saturation``, the fraction of the critic trunk's tanh units
with |z| > 0.99 on the batch: where tanh saturates, its gradient (1 - z^2) vanishes.
"""

import copy

import torch
import torch.nn as nn

from srl.agents.backbones.base import soft_update
from srl.data.augment import random_shift
from srl.nets.actor_critic import pre_tanh, trunk
from srl.nets.init import weight_init

LATENTS = ("trunk", "pretanh", "head", "encoder")
SATURATED = 0.99  # |tanh| above this: the unit passes less than 2% of its gradient

# Left out of torch.compile (a graph break in a compiled update): DrQ's shift stays eager, as the compiled update
# keeps augmentation out of its graph, and its CPU crop reads the shifts as Python ints, which Dynamo would
# specialise on.
_shift = torch.compiler.disable(random_shift)


class LatentSpace(nn.Module):
    def __init__(self, kind, repr_dim, feature_dim):
        super().__init__()
        if kind not in LATENTS:
            raise ValueError(f"latent {kind!r} is not one of {', '.join(LATENTS)}")
        self.kind = kind
        self.head = trunk(repr_dim, feature_dim) if kind == "head" else None
        if self.head is not None:
            self.head.apply(weight_init)
        self.dim = repr_dim if kind == "encoder" else feature_dim

    def forward(self, encoded):
        """z of the batch, with gradient, as fp32 (the distances are sums of many small squares)."""
        if self.kind == "trunk":
            return encoded.trunk.float()
        if self.kind == "pretanh":
            return encoded.pre_tanh.float()
        if self.kind == "head":
            return self.head(encoded.h).float()
        return encoded.h.float()

    @torch.no_grad()
    def saturation(self, encoded):
        """{"trunk_saturation": fraction of the trunk's tanh units at |z| > 0.99} when this latent is the trunk's
        (before or after its tanh) and the trunk ends in a tanh (DrQ-v2's; SAC's has none), else {}."""
        if self.kind not in ("trunk", "pretanh") or encoded.pre_tanh is encoded.trunk:
            return {}
        return {"trunk_saturation": (encoded.trunk.detach().abs() > SATURATED).float().mean()}

    @torch.no_grad()
    def frozen(self, agent, obs, augment=True):
        """sg(z) of other observations (the next ones, for a latent model), with a fresh random shift on pixels
        unless ``augment=False`` (what the agent sees when it acts)."""
        return self.encode(agent, obs, augment)

    def encode(self, agent, obs, augment=True, encoder=None, trunk=None):
        """z of other observations through the current encoder (or ``encoder`` and ``trunk``, a target's copies),
        with gradient unless called under no_grad."""
        if agent.augment and augment:
            obs = _shift(obs, gather=getattr(agent, "gather_crop", None))
        h = (agent.encoder if encoder is None else encoder)(obs)
        trunk = agent.critic.trunk if trunk is None else trunk
        if self.kind == "trunk":
            h = trunk(h)
        elif self.kind == "pretanh":
            h = pre_tanh(trunk, h)
        elif self.kind == "head":
            h = self.head(h)
        return h.float()


class TargetLatent(nn.Module):
    """sg z through a slow copy of the encoder, for the objectives whose targets read one (MICo, SimSR).

    On a backbone that keeps a target encoder (SAC's, moved by its own EMA every ``sac.target_update_freq``
    steps at ``sac.encoder_tau``, as in the SAC codes of MICo and SimSR) it is that one; on DrQ-v2's, which has
    none, this module keeps copies of the encoder and the critic trunk and moves them by ``tau`` at each update
    (``step``). A ``head`` latent goes through the objective's own head, under no_grad.
    """

    def __init__(self, latent, tau):
        super().__init__()
        self.latent, self.tau = latent, tau
        self.encoder = self.trunk = None

    def attach(self, agent):
        if getattr(agent, "encoder_target", None) is None:
            self.encoder = copy.deepcopy(agent.encoder).requires_grad_(False)
            self.trunk = copy.deepcopy(agent.critic.trunk).requires_grad_(False)

    @torch.no_grad()
    def forward(self, agent, obs, augment=True):
        if self.encoder is None:
            return self.latent.encode(agent, obs, augment, agent.encoder_target, agent.critic_target.trunk)
        return self.latent.encode(agent, obs, augment, self.encoder, self.trunk)

    def step(self, agent):
        if self.encoder is not None:
            soft_update(agent.encoder, self.encoder, self.tau)
            soft_update(agent.critic.trunk, self.trunk, self.tau)
