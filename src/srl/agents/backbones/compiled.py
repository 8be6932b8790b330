"""The pieces of ``DrQV2Agent.update``, run as plain calls (:class:`EagerSteps`) or through ``torch.compile``
(:class:`CompiledSteps`, ``compile=true``). The update itself is written once, in ``DrQV2Agent.update``; these
classes only say how each piece runs.

Compiled, the augmented batch enters four compiled functions (encoder, critic and objective losses; their Adam
steps and the target EMA; the actor loss; its Adam step); the two backwards run AOTAutograd's compiled backward
graphs in between. Eager around the compiled parts: moving the batch, DrQ's random shift of obs and next_obs
(and, as a graph break inside an objective's loss, the shift of the frames its latent model reads), the
``zero_grad`` calls and the ``backward`` calls.

The exploration std enters as a 0-d tensor refilled in place every update, so its schedule recompiles nothing.
On CUDA with ``cuda_graphs`` the mode is ``reduce-overhead``: each update starts a new cudagraph-trees step
(``cudagraph_mark_step_begin``) and the metrics are cloned out of the graphs' memory, which the next replay
overwrites. Elsewhere the default mode.
"""

import torch

from srl.agents.objectives.base import Encoded


class EagerSteps:
    """Each piece as the agent's own method. The std is read when needed (None), after a mechanism has seen the
    batch (DrM's std follows the dormant ratio of this update's actor forward)."""

    def __init__(self, agent):
        self.agent = agent

    def begin(self):
        """Nothing to do before an eager update (a compiled one starts a CUDA-graph step here)."""

    def std(self, step):
        return None

    def encode(self, obs):
        return self.agent.encode(obs)

    def critic_pass(self, batch, std, step):
        return self.agent.critic_pass(batch, std, step)

    def objective_loss(self, encoded, batch, step, metrics):
        return self.agent.objective_loss(encoded, batch, step, metrics)

    def step_encoder_and_critic(self, loss):
        self.agent.step_encoder_and_critic(loss)

    def step_representation(self, loss):
        self.agent.step_representation(loss)

    def actor_step(self, h, std, step, proprio, mean):
        return self.agent.update_actor(h, step, proprio, mean)

    def soft_update(self):
        self.agent.soft_update_target()

    def finish(self, metrics):
        return metrics


class CompiledSteps(EagerSteps):
    """The same pieces through ``torch.compile`` (no mechanism: its hooks run on the host).

    * ``losses``: the agent's ``critic_pass``; then ``objective_losses``, one compiled function per objective, on
      the same h and z (their sum with the critic loss is one eager add each);
    * ``step_critic``: the encoder's, critic's and objectives' Adam steps, then the target EMA (it reads only the
      critic, which the actor step leaves alone, so it may come before the actor update);
    * with an objective's own encoder step (``encoder_step`` after or before): ``encode_compiled``, the second
      encoding, and ``step_objectives``, the representation Adam's and the objectives' steps; after the critic's,
      they move the critic's trunk, so the target EMA follows them;
    * ``actor_loss``: the actor loss and its metrics on sg h, the critic's parameters frozen for the call so the
      compiled backward computes the actor's gradients only (the eager update gets the same with ``inputs=``);
    * ``step_actor``: the actor's Adam step.
    """

    def __init__(self, agent, cuda_graphs=True):
        super().__init__(agent)
        self.cuda_graphs = bool(cuda_graphs) and agent.device.type == "cuda"
        mode = "reduce-overhead" if self.cuda_graphs else None
        self.std_value = torch.zeros((), device=agent.device)
        self.prepare_optimizers()
        self.losses = torch.compile(self._losses, mode=mode)
        # One compiled loss per objective, called from a Python loop here: an objective's own random shift (a graph
        # break) inside a loop that Dynamo unrolls would make it give up on the whole loop.
        # Compiled as they are (under the autocast they run in), so ``step`` reaches them only as an argument.
        self.objective_losses = [torch.compile(objective.loss, mode=mode) for objective in agent.objectives]
        self.step_critic = torch.compile(self._step_critic, mode=mode)
        if agent.encoder_step != "summed":  # the objectives' own encoder step: a second encoding, a second Adam step
            self.encode_compiled = torch.compile(self._encode, mode=mode)
            self.step_objectives = torch.compile(self._step_objectives, mode=mode)
        self.actor_loss = torch.compile(self._actor_loss, mode=mode)
        self.step_actor = torch.compile(self._step_actor, mode=mode)

    def prepare_optimizers(self):
        """Create every Adam state now (the state Adam would create at its first step), with the step count of a
        host-side Adam as a float64 tensor: eager Adam reads it with ``.item()`` and computes its bias corrections in
        doubles, a compiled step in the count's dtype, and 1 - 0.999^t loses ~1e-5 of itself in fp32 for small t.
        Called again after loading a checkpoint. Capturable Adams keep their fp32 device counts."""
        for optimizer in self.agent.optimizers().values():
            for group in optimizer.param_groups:
                host = not (group["capturable"] or group["fused"])
                for p in group["params"]:
                    state = optimizer.state[p]
                    if not state:
                        zeros = torch.zeros((), dtype=torch.float64 if host else torch.float32,
                                            device="cpu" if host else p.device)
                        state.update(step=zeros, exp_avg=torch.zeros_like(p, memory_format=torch.preserve_format),
                                     exp_avg_sq=torch.zeros_like(p, memory_format=torch.preserve_format))
                        if group["amsgrad"]:
                            state["max_exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                    elif host:
                        state["step"] = state["step"].to(torch.float64)

    # --- the pieces, as the update calls them ---
    def begin(self):
        if self.cuda_graphs:
            torch.compiler.cudagraph_mark_step_begin()

    def std(self, step):
        self.std_value.fill_(self.agent.std(step))
        return self.std_value

    def encode(self, obs):
        return Encoded(*self.encode_compiled(obs))

    def critic_pass(self, batch, std, step):
        loss, h, z, pre_tanh, metrics = self.losses(batch, std, step)
        return loss, Encoded(h=h, trunk=z, pre_tanh=pre_tanh), None, metrics

    def objective_loss(self, encoded, batch, step, metrics):
        loss = None
        with self.agent.autocast():
            for objective_loss in self.objective_losses:
                extra, objective_metrics = objective_loss(self.agent, encoded, batch, step)
                loss = extra if loss is None else loss + extra
                metrics.update(objective_metrics)
        return loss

    def step_encoder_and_critic(self, loss):
        for optimizer in self.agent.critic_step_optimizers():
            optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.step_critic()

    def step_representation(self, loss):
        for optimizer in self.agent.representation_step_optimizers():
            optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.step_objectives()

    def actor_step(self, h, std, step, proprio, mean):
        agent = self.agent
        frozen = [p for p in agent.critic.parameters() if p.requires_grad]
        for p in frozen:
            p.requires_grad_(False)
        try:
            loss, metrics = self.actor_loss(h, std, proprio)
        finally:
            for p in frozen:
                p.requires_grad_(True)
        agent.actor_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.step_actor()
        return metrics

    def soft_update(self):
        pass  # inside step_critic or step_objectives, whichever moves the critic last

    def finish(self, metrics):
        if self.cuda_graphs:  # outputs of a CUDA graph live in its pool until the next replay
            return {key: value.clone() for key, value in metrics.items()}
        return metrics

    # --- the compiled functions ---
    def _losses(self, batch, std, step):
        loss, encoded, _, metrics = self.agent.critic_pass(batch, std, step)
        return loss, encoded.h, encoded.trunk, encoded.pre_tanh, metrics

    def _encode(self, obs):
        encoded = self.agent.encode(obs)
        return encoded.h, encoded.trunk, encoded.pre_tanh

    def _step_critic(self):
        agent = self.agent
        for optimizer in agent.critic_step_optimizers():
            optimizer.step()
        if agent.encoder_step != "after":  # the target EMA reads the trunk, which an objective's later step moves
            agent.soft_update_target()

    def _step_objectives(self):
        agent = self.agent
        for optimizer in agent.representation_step_optimizers():
            optimizer.step()
        if agent.encoder_step == "after":
            agent.soft_update_target()

    def _actor_loss(self, h, std, proprio):
        loss, dist, action = self.agent.actor_loss(h, std, proprio)
        return loss, self.agent.actor_metrics(loss, dist, action)

    def _step_actor(self):
        self.agent.actor_opt.step()
