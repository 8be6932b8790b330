"""Which representation a bisimulation objective shapes (spec/algorithms.md 8.3, ambiguity 8).

* ``trunk`` (default): z = trunk_Q(E(s)), the critic's 50-d Linear -> LayerNorm -> tanh, the DrQ-v2
  analogue of DBC's critic-encoder embedding; the objective's gradient reaches encoder and critic trunk.
* ``head``: the objective's own Linear -> LayerNorm -> tanh on E(s); the critic trunk is left alone.
* ``encoder``: z = E(s) itself (39200-d on pixels, which makes the latent model large).
"""

import torch
import torch.nn as nn

from srl.data.augment import random_shift
from srl.nets.actor_critic import trunk
from srl.nets.init import weight_init

LATENTS = ("trunk", "head", "encoder")

# Left out of torch.compile (a graph break in a compiled update): DrQ's shift stays eager, as the brief of the
# compiled update has it, and its CPU crop reads the shifts as Python ints, which Dynamo would specialise on.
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
        if self.kind == "head":
            return self.head(encoded.h).float()
        return encoded.h.float()

    @torch.no_grad()
    def frozen(self, agent, obs, augment=True):
        """sg(z) of other observations (the next ones, for a latent model), with a fresh random shift on pixels
        unless ``augment=False`` (what the agent sees when it acts)."""
        return self.encode(agent, obs, augment)

    def encode(self, agent, obs, augment=True):
        """z of other observations through the current encoder, with gradient unless called under no_grad."""
        if agent.augment and augment:
            obs = _shift(obs, gather=getattr(agent, "gather_crop", None))
        h = agent.encoder(obs)
        if self.kind == "trunk":
            h = agent.critic.trunk(h)
        elif self.kind == "head":
            h = self.head(h)
        return h.float()
