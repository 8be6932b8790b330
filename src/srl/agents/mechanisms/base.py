"""The backbone's second plug-in point: mechanisms, which change its own learning rule.

An :class:`~srl.agents.objectives.base.Objective` adds a loss; a mechanism changes what the backbone does with
its losses, as DrM does: how much it explores, what the critic's target is, when the networks are reset.
``DrQV2Agent.update`` calls its hooks in this order, around its own steps:

    before_update(agent, step)                 once, before anything else (DrM: perturb the networks)
    encode the batch; observe(agent, encoded, batch, step)   before the critic loss (DrM: the actor forward the
                                               actor loss reuses, its dormant ratio, its value's own step)
    critic loss, whose target bootstraps from target_value(agent, next_h, next_proprio, min_k Qbar_k)
    actor loss with the std exploration_std(agent, step), which acting uses too

and ``attach(agent)`` once the agent's networks exist. Every hook defaults to the plain backbone, so a
mechanism overrides only what it changes.
"""

import torch.nn as nn


class Mechanism(nn.Module):
    name = "mechanism"

    def attach(self, agent):
        """Called once the agent's networks exist (hooks on them are set here)."""

    def before_update(self, agent, step):
        return {}

    def observe(self, agent, encoded, batch, step):
        """Look at the update's encoding before the critic's loss; returns ``(actor_mean, metrics)``, the actor's
        mean on sg h if it ran the actor (the actor loss then reuses it) or None."""
        return None, {}

    def exploration_std(self, agent, step):
        return agent.stddev(step)

    def target_value(self, agent, next_h, next_proprio, target_q):
        return target_q

    def optimizers(self):
        """The mechanism's optimisers, for checkpoints."""
        return {}
