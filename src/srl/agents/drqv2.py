"""The DrQ-v2 backbone (Yarats et al. 2021), with a plug-in point for representation objectives.

Per update, on a batch (s_t, a_t, R_t, Gamma_t, s_{t+n}) whose frames are augmented independently:

    h = E(aug s_t),  z = trunk_Q(h),  h' = sg(E(aug s_{t+n}))
    y = R_t + Gamma_t * min_k Qbar_k(h', clamp(mu(h') + clip(sigma xi, -c, c)))        (target, no grad)
    L_Q = (Q_1(z, a_t) - y)^2 + (Q_2(z, a_t) - y)^2        -> steps encoder and critic (and objectives)
    L_pi = -min_k Q_k(sg h, clamp(mu(sg h) + clip(sigma xi, -c, c)))                 -> steps the actor only
    Qbar <- tau Q + (1 - tau) Qbar

Objectives add their losses to L_Q before the one backward, reading the same h and z (computed once);
the actor never trains the encoder. A mechanism (srl/agents/mechanism.py: DrM) changes the std, the
bootstrap value and when the networks are reset, through hooks called in the order that file gives.
With ``proprio_dim`` > 0 (Adroit's hand state, ambiguity 20) actor and critic fuse q_t (q_{t+n} in the
target) after their trunks, DrM's way; z stays the image feature.
"""

import contextlib
import copy

import torch
import torch.nn.functional as F

from srl.agents.backbone import Backbone
from srl.agents.objective import Encoded
from srl.data.augment import random_shift
from srl.nets.actor_critic import Actor, Critic, TruncatedNormal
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
        self.encoder_opt = torch.optim.Adam(self.encoder.parameters(), lr=cfg.lr)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.lr)
        self.objective_opt = self.objective_optimizer(cfg.lr)
        self.precision = cfg.precision
        self.num_updates = 0
        if self.device.type == "cpu":
            keep_freed_memory()

    def autocast(self):
        if self.precision == "bf16":
            return torch.autocast(self.device.type, dtype=torch.bfloat16)
        return contextlib.nullcontext()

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
        if self.mechanism is not None:
            optimizers.update(self.mechanism.optimizers())
        return optimizers

    def std(self, step):
        """The exploration std at ``step``: the schedule's, unless a mechanism sets it."""
        if self.mechanism is not None:
            return self.mechanism.exploration_std(self, step)
        return self.stddev(step)

    # --- acting ---
    @torch.no_grad()
    def act(self, obs, step, eval_mode, proprio=None):
        obs = torch.as_tensor(obs, device=self.device).unsqueeze(0)
        if proprio is not None:
            proprio = torch.as_tensor(proprio, dtype=torch.float32, device=self.device).unsqueeze(0)
        with self.autocast():
            dist = self.actor(self.encoder(obs), self.std(step), proprio)
            action = dist.mean if eval_mode else dist.sample(clip=None)
        return action.float().cpu().numpy()[0]

    # --- learning ---
    def update(self, batch, step):
        mechanism = self.mechanism
        metrics = mechanism.before_update(self, step) if mechanism is not None else {}
        batch = batch.to(self.device)
        obs, next_obs = batch.obs, batch.next_obs
        if self.augment:
            obs, next_obs = random_shift(obs), random_shift(next_obs)
        batch.obs, batch.next_obs = obs, next_obs
        with self.autocast():
            h = self.encoder(obs)
            z = self.critic.trunk(h)
            with torch.no_grad():
                next_h = self.encoder(next_obs)
            actor_mean = None
            if mechanism is not None:
                # The actor update's forward, made before the critic step (which leaves the actor alone) so
                # that the mechanism can read it first; the std is not needed for the mean.
                with mechanism.actor_recording():
                    actor_mean = self.actor(h.detach(), 1.0, batch.proprio).mean
                metrics.update(mechanism.after_actor_forward(self, step))
                metrics.update(mechanism.update(self, Encoded(h=h, trunk=z), batch, step))
            critic_loss, critic_metrics = self.critic_loss(z, batch.action, batch.reward, batch.discount, next_h,
                                                           step, batch.proprio, batch.next_proprio)
            metrics.update(critic_metrics)
            loss = self.add_objective_losses(critic_loss, Encoded(h=h, trunk=z), batch, step, metrics)
        self.step_encoder_and_critic(loss)

        metrics.update(self.update_actor(h.detach(), step, batch.proprio, actor_mean))
        self.soft_update_target()
        self.num_updates += 1
        return metrics

    def critic_loss(self, z, action, reward, discount, next_h, step, proprio=None, next_proprio=None):
        """The n-step double-Q loss on the trunk output z = trunk_Q(h) (shared with the objectives)."""
        std = self.std(step)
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
        with self.autocast():
            std = self.std(step)
            dist = self.actor(h, std, proprio) if mean is None else TruncatedNormal(mean, std)
            action = dist.sample(clip=self.stddev_clip)
            q1, q2 = self.critic(h, action, proprio)
            loss = -torch.min(q1, q2).float().mean()
        self.actor_opt.zero_grad(set_to_none=True)
        # Only the actor's gradients: the critic's would be computed and thrown away (the next update's
        # zero_grad clears them), and h is detached, so the encoder sees nothing either way.
        loss.backward(inputs=[p for p in self.actor.parameters() if p.requires_grad])
        self.actor_opt.step()
        return {"actor_loss": loss.detach(), "actor_logprob": dist.log_prob(action).sum(-1).float().mean().detach(),
                "actor_ent": dist.entropy().sum(-1).float().mean().detach()}

    @torch.no_grad()
    def soft_update_target(self):
        online = list(self.critic.parameters()) + list(self.critic.buffers())
        target = list(self.critic_target.parameters()) + list(self.critic_target.buffers())
        torch._foreach_lerp_(target, online, self.tau)
