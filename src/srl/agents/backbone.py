"""What every backbone (DrQ-v2's, SAC's) shares: the objectives it carries, their replay windows and
intrinsic rewards, how many updates a step makes, and checkpoints of its modules and optimisers.

A backbone sets ``device``, ``encoder``, ``critic`` (whose ``trunk`` maps the encoder output to the latent
the objectives read), ``objectives``, ``augment`` (whether pixels get DrQ's random shift), ``num_updates``,
and implements ``act``, ``update``, ``modules`` and ``optimizers``.
"""

import torch


def adam_options(device, capturable, compiled):
    """Keyword arguments of the backbone's Adams: none on the CPU (today's Adam, whatever the switches); on CUDA
    with ``capturable``, the step count on the device, and the fused kernel when the step runs eagerly. A compiled
    step uses the capturable foreach Adam instead: Inductor fuses its foreach ops itself and can record them in a
    CUDA graph, where the fused op would be an opaque call (PyTorch's own compiled-optimizer benchmarks do the same).
    """
    if torch.device(device).type != "cuda" or not capturable:
        return {}
    return {"capturable": True, "foreach": True} if compiled else {"capturable": True, "fused": True}


class Backbone:
    adam_options = {}  # extra Adam keywords (see adam_options); a backbone sets them before making its optimisers

    def objective_optimizer(self, lr):
        """One Adam over every objective's parameter groups (an objective may give some their own rate)."""
        groups = [group for objective in self.objectives for group in objective.param_groups(lr)]
        groups = [group for group in groups if group["params"]]
        return torch.optim.Adam(groups, lr=lr, **self.adam_options) if groups else None

    @property
    def window(self):
        return max((objective.window for objective in self.objectives), default=0)

    @property
    def window_obs(self):
        return max((objective.window_obs for objective in self.objectives), default=0)

    @property
    def gives_reward_bonus(self):
        return any(objective.gives_reward_bonus for objective in self.objectives)

    def reward_bonus(self, obs, action, next_obs):
        """The objectives' intrinsic reward for one transition (stacked observations), added before storage."""
        return sum(objective.reward_bonus(self, obs, action, next_obs) for objective in self.objectives
                   if objective.gives_reward_bonus)

    def add_objective_losses(self, loss, encoded, batch, step, metrics):
        """The critic loss plus every objective's, on the same encoding; their metrics join ``metrics``."""
        for objective in self.objectives:
            objective_loss, objective_metrics = objective.loss(self, encoded, batch, step)
            loss = loss + objective_loss
            metrics.update(objective_metrics)
        return loss

    def step_encoder_and_critic(self, loss):
        """One backward of the summed loss; steps the encoder's, the critic's and the objectives' Adam."""
        optimizers = [self.encoder_opt, self.critic_opt] + ([self.objective_opt] if self.objective_opt else [])
        for optimizer in optimizers:
            optimizer.zero_grad(set_to_none=True)
        loss.backward()
        for optimizer in optimizers:
            optimizer.step()

    def updates_at(self, step, seed_steps, every):
        """Gradient steps to make at agent step ``step``: one every ``every`` steps after the seed phase."""
        return int(step >= seed_steps and step % every == 0)

    # --- checkpoints ---
    def state_dict(self):
        state = {name: module.state_dict() for name, module in self.modules().items()}
        state.update({name: opt.state_dict() for name, opt in self.optimizers().items()})
        state["num_updates"] = self.num_updates
        return state

    def load_state_dict(self, state):
        for name, module in self.modules().items():
            module.load_state_dict(state[name])
        for name, opt in self.optimizers().items():
            opt.load_state_dict(state[name])
        self.num_updates = int(state["num_updates"])
