"""The DrQ-v2 backbone (Yarats et al. 2021), with a plug-in point for representation objectives.

Per update, on a batch (s_t, a_t, R_t, Gamma_t, s_{t+n}) whose frames are augmented independently:

    h = E(aug s_t),  z = trunk_Q(h),  h' = sg(E(aug s_{t+n}))
    y = R_t + Gamma_t * min_k Qbar_k(h', clamp(mu(h') + clip(sigma xi, -c, c)))        (target, no grad)
    L_Q = (Q_1(z, a_t) - y)^2 + (Q_2(z, a_t) - y)^2        -> steps encoder and critic (and objectives)
    L_pi = -min_k Q_k(sg h, clamp(mu(sg h) + clip(sigma xi, -c, c)))                 -> steps the actor only
    Qbar <- tau Q + (1 - tau) Qbar

Objectives add their losses to L_Q before the one backward, reading the same h and z (computed once), or
step the encoder on their own after or before the critic's step (``encoder_step``, srl/agents/objectives/base.py;
``Backbone.learn`` orders the steps); the actor reads sg h of the critic's encoding and never trains the
encoder. A mechanism (srl/agents/mechanisms/base.py: DrM) changes the std, the
bootstrap value and when the networks are reset, through hooks called in the order that file gives.
With ``proprio_dim`` > 0 (Adroit's hand state, ambiguity 20) actor and critic fuse q_t (q_{t+n} in the
target) after their trunks, DrM's way; z stays the image feature.

``compile=true`` runs the same update through ``torch.compile`` (see :class:`CompiledUpdate`): the augmented
batch enters four compiled functions (encoder, critic and objective losses; their Adam steps and the target
EMA; the actor loss; its Adam step), the two backwards run AOTAutograd's compiled backward graphs in between.
"""

import contextlib
import copy

import torch
import torch.nn.functional as F

from srl.agents.backbones.base import Backbone, adam_options
from srl.agents.objectives.base import Encoded
from srl.data.augment import random_shift
from srl.errors import UserError
from srl.nets.actor_critic import Actor, Critic, TruncatedNormal, trunk_forward
from srl.nets.encoders import make_encoder
from srl.utils.malloc import keep_freed_memory
from srl.utils.schedule import parse_schedule


class DrQV2Agent(Backbone):
    """``objectives``: Objective modules, or a function of the encoder's output size that builds them;
    ``mechanism``: a Mechanism, or such a function, or None for the plain backbone."""

    def __init__(self, obs_shape, obs_dtype, action_dim, cfg, device, objectives=(), proprio_dim=0,
                 mechanism=None, critic_head="mlp"):
        self.device = torch.device(device)
        self.stddev = parse_schedule(cfg.stddev_schedule)
        self.stddev_clip = cfg.stddev_clip
        self.tau = cfg.critic_target_tau
        self.pixels = obs_dtype == torch.uint8
        self.augment = self.pixels  # DrQ's random shift on every pixel batch
        # The device data path crops by one gather (device_pipeline; None: whenever the frames are off the CPU).
        self.gather_crop = cfg.device_pipeline
        self.encoder = make_encoder(obs_shape, obs_dtype, channels_last=cfg.channels_last).to(self.device)
        repr_dim = self.encoder.repr_dim
        self.proprio_dim = proprio_dim
        self.actor = Actor(repr_dim, action_dim, cfg.feature_dim, cfg.hidden_dim, proprio_dim).to(self.device)
        self.critic = Critic(repr_dim, action_dim, cfg.feature_dim, cfg.hidden_dim, proprio_dim,
                             critic_head).to(self.device)
        self.critic_target = copy.deepcopy(self.critic)
        self.critic_target.requires_grad_(False)
        if callable(objectives):
            objectives = objectives(repr_dim)
        self.objectives = torch.nn.ModuleList(objectives).to(self.device)
        if callable(mechanism) and not isinstance(mechanism, torch.nn.Module):
            mechanism = mechanism(repr_dim)
        self.mechanism = mechanism.to(self.device) if mechanism is not None else None
        if self.mechanism is not None:
            self.mechanism.attach(self)
        if cfg.compile and self.mechanism is not None:
            raise UserError(f"compile=true covers the plain backbone and its objectives, not the {self.mechanism.name} "
                            "mechanism's host-side hooks: pass compile=false")
        self.adam_options = adam_options(self.device, cfg.capturable, cfg.compile)
        self.encoder_opt = torch.optim.Adam(self.encoder.parameters(), lr=cfg.lr, **self.adam_options)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr, **self.adam_options)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.lr, **self.adam_options)
        self.objective_opt = self.objective_optimizer(cfg.lr)
        self.representation_opt = self.representation_optimizer(cfg.lr)
        self.precision = cfg.precision
        self.num_updates = 0
        self.compiled = CompiledUpdate(self, cuda_graphs=cfg.cuda_graphs) if cfg.compile else None
        if self.device.type == "cpu":
            keep_freed_memory()

    def autocast(self):
        if self.precision == "bf16":
            return torch.autocast(self.device.type, dtype=torch.bfloat16)
        return contextlib.nullcontext()

    def shift(self, frames):
        """DrQ's random shift, by the crop of the data path in use (both give the same frames)."""
        return random_shift(frames, gather=self.gather_crop)

    def modules(self):
        modules = {"encoder": self.encoder, "actor": self.actor, "critic": self.critic,
                   "critic_target": self.critic_target, "objectives": self.objectives}
        if self.mechanism is not None:
            modules["mechanism"] = self.mechanism
        return modules

    def optimizers(self):
        optimizers = {"encoder_opt": self.encoder_opt, "actor_opt": self.actor_opt, "critic_opt": self.critic_opt}
        if self.objective_opt is not None:
            optimizers["objective_opt"] = self.objective_opt
        if self.representation_opt is not None:
            optimizers["representation_opt"] = self.representation_opt
        if self.mechanism is not None:
            optimizers.update(self.mechanism.optimizers())
        return optimizers

    def load_state_dict(self, state):
        super().load_state_dict(state)
        if self.compiled is not None:
            self.compiled.prepare_optimizers()

    def std(self, step):
        """The exploration std at ``step``: the schedule's, unless a mechanism sets it."""
        if self.mechanism is not None:
            return self.mechanism.exploration_std(self, step)
        return self.stddev(step)

    # --- acting ---
    @torch.no_grad()
    def act(self, obs, step, eval_mode, proprio=None, batched=False):
        """The action for one stacked observation, or with ``batched`` for a stack of them (one forward pass
        for every environment)."""
        obs = torch.as_tensor(obs, device=self.device)
        obs = obs if batched else obs.unsqueeze(0)
        if proprio is not None:
            proprio = torch.as_tensor(proprio, dtype=torch.float32, device=self.device)
            proprio = proprio if batched else proprio.unsqueeze(0)
        with self.autocast():
            dist = self.actor(self.encoder(obs), self.std(step), proprio)
            action = dist.mean if eval_mode else dist.sample(clip=None)
        action = action.float().cpu().numpy()
        return action if batched else action[0]

    # --- learning ---
    def encode(self, obs):
        """h = E(obs), z = trunk_Q(h) and z's pre-tanh LN(W h), each computed once (under the autocast in use)."""
        with self.autocast():
            h = self.encoder(obs)
            pre_tanh, z = trunk_forward(self.critic.trunk, h)
        return Encoded(h=h, trunk=z, pre_tanh=pre_tanh)

    def update(self, batch, step):
        if self.compiled is not None:
            return self.compiled.update(batch, step)
        mechanism = self.mechanism
        metrics = mechanism.before_update(self, step) if mechanism is not None else {}
        batch = batch.to(self.device)
        obs, next_obs = batch.obs, batch.next_obs
        if self.augment:
            obs, next_obs = self.shift(obs), self.shift(next_obs)
        batch.obs, batch.next_obs = obs, next_obs
        actor_mean = None

        def critic_loss(encoded):
            nonlocal actor_mean
            with self.autocast():
                with torch.no_grad():
                    next_h = self.encoder(next_obs)
                if mechanism is not None:
                    # The actor update's forward, made before the critic step (which leaves the actor alone) so
                    # that the mechanism can read it first; the std is not needed for the mean.
                    with mechanism.actor_recording():
                        actor_mean = self.actor(encoded.h.detach(), 1.0, batch.proprio).mean
                    metrics.update(mechanism.after_actor_forward(self, step))
                    metrics.update(mechanism.update(self, encoded, batch, step))
                loss, critic_metrics = self.critic_loss(encoded.trunk, batch.action, batch.reward, batch.discount,
                                                        next_h, step, batch.proprio, batch.next_proprio)
            metrics.update(critic_metrics)
            return loss

        encoded = self.learn(lambda: self.encode(obs), critic_loss, batch, step, metrics)
        metrics.update(self.update_actor(encoded.h.detach(), step, batch.proprio, actor_mean))
        self.soft_update_target()
        self.num_updates += 1
        return metrics

    def critic_loss(self, z, action, reward, discount, next_h, step, proprio=None, next_proprio=None, std=None):
        """The n-step double-Q loss on the trunk output z = trunk_Q(h) (shared with the objectives);
        ``std``: the exploration std if the caller has it (the compiled update passes a 0-d tensor)."""
        std = self.std(step) if std is None else std
        with torch.no_grad():
            next_action = self.actor(next_h, std, next_proprio).sample(clip=self.stddev_clip)
            target_q1, target_q2 = self.critic_target(next_h, next_action, next_proprio)
            next_value = torch.min(target_q1, target_q2).float()
            if self.mechanism is not None:
                next_value = self.mechanism.target_value(self, next_h, next_proprio, next_value)
            target_q = reward + discount * next_value
        q1, q2 = self.critic.heads(z, action, proprio)
        loss = F.mse_loss(q1.float(), target_q) + F.mse_loss(q2.float(), target_q)
        metrics = {"critic_loss": loss.detach(), "critic_q1": q1.detach().float().mean(),
                   "critic_q2": q2.detach().float().mean(), "critic_target_q": target_q.mean(),
                   "batch_reward": reward.mean()}
        return loss, metrics

    def update_actor(self, h, step, proprio=None, mean=None):
        """The actor step on sg(h); ``mean``: the actor's output on h if the update already computed it."""
        loss, dist, action = self.actor_loss(h, self.std(step), proprio, mean)
        self.actor_opt.zero_grad(set_to_none=True)
        # Only the actor's gradients: the critic's would be computed and thrown away (the next update's
        # zero_grad clears them), and h is detached, so the encoder sees nothing either way.
        loss.backward(inputs=[p for p in self.actor.parameters() if p.requires_grad])
        self.actor_opt.step()
        return self.actor_metrics(loss, dist, action)

    def actor_loss(self, h, std, proprio=None, mean=None):
        """L_pi = -min_k Q_k(h, a), a = clamp(mu(h) + clip(std xi)); with the distribution and the action."""
        with self.autocast():
            dist = self.actor(h, std, proprio) if mean is None else TruncatedNormal(mean, std)
            action = dist.sample(clip=self.stddev_clip)
            q1, q2 = self.critic(h, action, proprio)
            loss = -torch.min(q1, q2).float().mean()
        return loss, dist, action

    @staticmethod
    def actor_metrics(loss, dist, action):
        return {"actor_loss": loss.detach(), "actor_logprob": dist.log_prob(action).sum(-1).float().mean().detach(),
                "actor_ent": dist.entropy().sum(-1).float().mean().detach()}

    @torch.no_grad()
    def soft_update_target(self):
        online = list(self.critic.parameters()) + list(self.critic.buffers())
        target = list(self.critic_target.parameters()) + list(self.critic_target.buffers())
        torch._foreach_lerp_(target, online, self.tau)


class CompiledUpdate:
    """``DrQV2Agent.update`` through ``torch.compile``, the same computation as the eager update (no mechanism).

    Eager, around the compiled parts: moving the batch, DrQ's random shift of obs and next_obs (and, as a graph
    break inside an objective's loss, the shift of the frames its latent model reads), the ``zero_grad`` calls
    and the two ``backward`` calls, which run AOTAutograd's compiled backward graphs. Compiled:

    * ``losses``: h = E(obs), z = trunk(h), sg E(next_obs) and the critic loss; then ``objective_losses``, one
      compiled function per objective, on the same h and z (their sum with the critic loss is one eager add each);
    * ``step_critic``: the encoder's, critic's and objectives' Adam steps, then the target EMA (it reads only the
      critic, which the actor step leaves alone, so it may come before the actor update);
    * with an objective's own encoder step (``encoder_step`` after or before): ``encode``, the second encoding,
      and ``step_objectives``, the representation Adam's and the objectives' steps, around the critic's; after
      the critic's, they move the critic's trunk, so the target EMA follows them;
    * ``actor_loss``: the actor loss and its metrics on sg h, the critic's parameters frozen for the call so the
      compiled backward computes the actor's gradients only (the eager update gets the same with ``inputs=``);
    * ``step_actor``: the actor's Adam step.

    The exploration std enters as a 0-d tensor refilled in place every update, so its schedule recompiles
    nothing. On CUDA with ``cuda_graphs`` the mode is ``reduce-overhead``: each update starts a new cudagraph-trees
    step (``cudagraph_mark_step_begin``) and the metrics are cloned out of the graphs' memory, which the next
    replay overwrites. Elsewhere the default mode.
    """

    def __init__(self, agent, cuda_graphs=True):
        self.agent = agent
        self.cuda_graphs = bool(cuda_graphs) and agent.device.type == "cuda"
        mode = "reduce-overhead" if self.cuda_graphs else None
        self.std = torch.zeros((), device=agent.device)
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

    def update(self, batch, step):
        agent = self.agent
        if self.cuda_graphs:
            torch.compiler.cudagraph_mark_step_begin()
        batch = batch.to(agent.device)
        if agent.augment:
            batch.obs, batch.next_obs = agent.shift(batch.obs), agent.shift(batch.next_obs)
        self.std.fill_(agent.std(step))
        mode, metrics = agent.encoder_step, {}

        if mode == "before":
            self.step_representation(self.objective_loss(self.encode(batch.obs), batch, step, metrics))
        loss, h, z, pre_tanh, critic_metrics = self.losses(batch, self.std, step)
        metrics.update(critic_metrics)
        encoded = Encoded(h=h, trunk=z, pre_tanh=pre_tanh)
        if mode == "summed" and len(agent.objectives):
            loss = loss + self.objective_loss(encoded, batch, step, metrics)
        for optimizer in agent.critic_step_optimizers():
            optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.step_critic()
        if mode == "after":
            self.step_representation(self.objective_loss(self.encode(batch.obs), batch, step, metrics))

        frozen = [p for p in agent.critic.parameters() if p.requires_grad]
        for p in frozen:
            p.requires_grad_(False)
        try:
            loss, actor_metrics = self.actor_loss(h.detach(), self.std, batch.proprio)
        finally:
            for p in frozen:
                p.requires_grad_(True)
        agent.actor_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.step_actor()
        metrics.update(actor_metrics)
        agent.num_updates += 1
        if self.cuda_graphs:  # outputs of a CUDA graph live in its pool until the next replay
            metrics = {key: value.clone() for key, value in metrics.items()}
        return metrics

    def objective_loss(self, encoded, batch, step, metrics):
        """``Backbone.objective_loss`` through each objective's compiled loss."""
        loss = None
        with self.agent.autocast():
            for objective_loss in self.objective_losses:
                extra, objective_metrics = objective_loss(self.agent, encoded, batch, step)
                loss = extra if loss is None else loss + extra
                metrics.update(objective_metrics)
        return loss

    def step_representation(self, loss):
        """``Backbone.step_representation`` with the compiled Adam steps."""
        for optimizer in self.agent.representation_step_optimizers():
            optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.step_objectives()

    def _losses(self, batch, std, step):
        agent = self.agent
        encoded = agent.encode(batch.obs)
        with agent.autocast():
            with torch.no_grad():
                next_h = agent.encoder(batch.next_obs)
            loss, metrics = agent.critic_loss(encoded.trunk, batch.action, batch.reward, batch.discount, next_h, step,
                                              batch.proprio, batch.next_proprio, std=std)
        return loss, encoded.h, encoded.trunk, encoded.pre_tanh, metrics

    def _encode(self, obs):
        encoded = self.agent.encode(obs)
        return encoded.h, encoded.trunk, encoded.pre_tanh

    def encode(self, obs):
        return Encoded(*self.encode_compiled(obs))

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
