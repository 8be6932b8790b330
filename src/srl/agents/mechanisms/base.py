"""The backbone's second plug-in point: mechanisms, which change its own learning rule.

An :class:`~srl.agents.objectives.base.Objective` adds a loss; a mechanism changes what the backbone does with
its losses, as DrM does: how much it explores, what the critic's target is, when the networks are reset.
``DrQV2Agent.update`` calls the hooks in this order, around its own steps:

    before_update(agent, step)               (perturb the networks, once every so many steps)
    encode the batch;  with actor_recording(): actor(sg h)   (the one actor forward of the update)
    after_actor_forward(agent, step)          (read what that forward showed, e.g. the dormant ratio)
    update(agent, encoded, batch, step)       (step the mechanism's own networks, on sg h, before the critic)
    critic loss, whose target's bootstrap value is target_value(agent, next_h, next_proprio, min_k Qbar_k)
    actor loss with the std exploration_std(agent, step), which acting uses too

Every hook defaults to the plain backbone, so a mechanism overrides only what it changes.
"""

import contextlib

import torch.nn as nn


class Mechanism(nn.Module):
    name = "mechanism"

    def attach(self, agent):
        """Called once the agent's networks exist (hooks on them are set here)."""

    def before_update(self, agent, step):
        return {}

    def actor_recording(self):
        return contextlib.nullcontext()

    def after_actor_forward(self, agent, step):
        return {}

    def exploration_std(self, agent, step):
        return agent.stddev(step)

    def target_value(self, agent, next_h, next_proprio, target_q):
        return target_q

    def update(self, agent, encoded, batch, step):
        """Train the mechanism's own networks (their own backward and step); return metrics."""
        return {}

    def optimizers(self):
        """The mechanism's optimisers, for checkpoints."""
        return {}
