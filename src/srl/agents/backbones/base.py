"""What every backbone (DrQ-v2's, SAC's) shares: the objectives it carries, their replay windows and
intrinsic rewards, where their encoder steps go relative to the critic's (``learn``), how many updates a
step makes, and checkpoints of its modules and optimisers.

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


@torch.no_grad()
def soft_update(online, target, tau):
    """target <- tau online + (1 - tau) target, parameters and buffers: the target networks' EMA."""
    torch._foreach_lerp_(list(target.parameters()) + list(target.buffers()),
                         list(online.parameters()) + list(online.buffers()), tau)


def backward_and_step(optimizers, loss):
    for optimizer in optimizers:
        optimizer.zero_grad(set_to_none=True)
    loss.backward()
    for optimizer in optimizers:
        optimizer.step()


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

    @property
    def encoder_step(self):
        """Where the objectives' encoder step goes: summed with the critic's, or a step of its own after or before
        it (srl/agents/objectives/base.py); one place for all of an agent's objectives."""
        steps = {objective.encoder_step for objective in self.objectives}
        if len(steps) > 1:
            raise ValueError(f"the objectives of one agent must share their encoder step, not {sorted(steps)}")
        return steps.pop() if steps else "summed"

    def representation_optimizer(self, lr):
        """The Adam of an objective's own encoder step: the encoder's and the critic trunk's parameters, moments
        apart from the critic's Adams (DBC's ``encoder_optimizer``); None when the objectives' losses are summed
        with the critic's."""
        if self.encoder_step == "summed":
            return None
        params = list(self.encoder.parameters()) + list(self.critic.trunk.parameters())
        return torch.optim.Adam(params, lr=lr, **self.adam_options)

    def objective_loss(self, encoded, batch, step, metrics):
        """The sum of every objective's loss on ``encoded``; their metrics join ``metrics``."""
        loss = None
        for objective in self.objectives:
            objective_loss, objective_metrics = objective.loss(self, encoded, batch, step)
            extra_loss, extra_metrics = objective.extras_loss(self, encoded, batch)  # Kemertas et al.'s ID
            if extra_loss is not None:
                objective_loss = objective_loss + extra_loss
            loss = objective_loss if loss is None else loss + objective_loss
            metrics.update(objective_metrics)
            metrics.update(extra_metrics)
        return loss

    def learn(self, encode, critic_pass, batch, step, metrics, steps=None):
        """The critic's encoder step and the objectives', in the order ``encoder_step`` gives; returns the
        encoding the critic's loss read. ``encode()`` encodes the batch with the encoder as it is now,
        ``critic_pass()`` encodes it and returns ``(encoded, the critic's loss on it)``. ``steps`` gives
        ``objective_loss``, ``step_encoder_and_critic`` and ``step_representation``: the backbone's own (eager), or
        their compiled versions (``CompiledSteps``)."""
        steps = self if steps is None else steps
        mode = self.encoder_step
        if mode == "before":
            steps.step_representation(steps.objective_loss(encode(), batch, step, metrics))
        encoded, loss = critic_pass()
        if mode == "summed" and len(self.objectives):  # the critic's loss first: the same sum as ever, bit for bit
            loss = loss + steps.objective_loss(encoded, batch, step, metrics)
        steps.step_encoder_and_critic(loss)
        if mode == "after":
            steps.step_representation(steps.objective_loss(encode(), batch, step, metrics))
        return encoded

    def critic_step_optimizers(self):
        """The Adams one backward of the critic's loss steps (with the objectives' when their losses are summed)."""
        summed = self.objective_opt is not None and self.encoder_step == "summed"
        return [self.encoder_opt, self.critic_opt] + ([self.objective_opt] if summed else [])

    def representation_step_optimizers(self):
        """The Adams an objective's own encoder step moves: encoder and trunk (their own moments), its parameters."""
        return [self.representation_opt] + ([self.objective_opt] if self.objective_opt else [])

    def step_encoder_and_critic(self, loss):
        """One backward of the critic's loss (summed with the objectives', if so); steps its Adams."""
        backward_and_step(self.critic_step_optimizers(), loss)

    def step_representation(self, loss):
        """One backward of the objectives' losses alone; steps encoder and trunk by their own Adam, and the
        objectives' parameters."""
        backward_and_step(self.representation_step_optimizers(), loss)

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
