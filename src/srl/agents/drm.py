"""DrM (Xu et al. 2024) as a mechanism of the DrQ-v2 backbone (spec/algorithms.md 4): the actor's dormant
ratio beta steers exploration, exploitation and periodic resets.

    beta        = pooled fraction of dormant units of the actor's Linear layers, on this update's batch
    sigma_t     = sigma(beta)                                   before awakening
                = max(sigma(beta), schedule(t - t_awake))       after (t_awake: first beta < beta*)
    L_V         = mean( |tau_e - 1[u > 0]| u^2 ),  u = V(sg h) - min_k Q_k(sg h, a_t)       (V's own Adam)
    y           = R + Gamma ( lambda V(h') + (1 - lambda) min_k Qbar_k(h', a') ),  lambda = lambda(beta)
    every N steps: theta <- alpha theta + (1 - alpha) theta_fresh on the Linear layers of encoder, actor,
                   critic, target critic and V, alpha = clip(1 - 2 beta, 0.2, max); all Adam states cleared

beta is read from the forward pass of the actor that the actor update makes anyway (hooks, no extra pass);
that forward is moved before the critic step, which does not change it (the critic step leaves the actor
alone). Not reproduced from the published code (spec 4.4 and 4.5): the broken ``max`` std type, and the
online Q values left attached in L_V (they are detached here; the gradient they carried was thrown away).

Groundwork for the baselines issue: the DMC form; MetaWorld's and Adroit's differences come with it.
"""

import torch

from srl.agents.dormant import (
    DormantMonitor, dormant_std, expectile_loss, perturb_factor, perturb_linear_, target_lambda,
)
from srl.agents.mechanism import Mechanism
from srl.nets.actor_critic import ValueNet


class DrMMechanism(Mechanism):
    name = "drm"

    def __init__(self, cfg, repr_dim, proprio_dim=0):
        super().__init__()
        self.cfg = cfg.drm
        self.seed_steps = cfg.num_seed_frames // cfg.action_repeat
        self.value = ValueNet(repr_dim, cfg.feature_dim, cfg.hidden_dim, proprio_dim)
        self.optimizer = torch.optim.Adam(self.value.parameters(), lr=cfg.lr)
        self.register_buffer("beta", torch.tensor(1.0))  # DrM starts fully dormant: sigma(1) ~ 1
        self.register_buffer("awaken_step", torch.tensor(-1, dtype=torch.long))  # -1: not yet
        self.monitor = None

    def attach(self, agent):
        self.monitor = DormantMonitor(agent.actor, self.cfg.dormant_threshold)

    def optimizers(self):
        return {"value_opt": self.optimizer}

    # --- the hooks ---
    def before_update(self, agent, step):
        if step == 0 or step % self.cfg.perturb_interval:
            return {}
        alpha = perturb_factor(float(self.beta), self.cfg.perturb_rate, self.cfg.min_perturb_factor,
                               self.cfg.max_perturb_factor)
        if alpha < 1.0:
            for module in (agent.encoder, agent.actor, agent.critic, agent.critic_target, self.value):
                perturb_linear_(module, alpha)  # the target critic draws a fresh init of its own
            for optimizer in [self.optimizer, *agent.optimizers().values()]:
                optimizer.state.clear()
        return {"drm_perturb_factor": torch.tensor(alpha)}

    def actor_recording(self):
        return self.monitor.recording()

    def after_actor_forward(self, agent, step):
        beta = self.monitor.ratio()
        self.beta.fill_(beta)
        cfg = self.cfg
        past_seed = step > self.seed_steps or not cfg.awaken_after_seed
        if int(self.awaken_step) < 0 and beta < cfg.target_dormant_ratio and past_seed:
            self.awaken_step.fill_(step)
        return {"actor_dormant_ratio": torch.tensor(beta), "drm_lambda": torch.tensor(self.target_lambda()),
                "drm_awakened": torch.tensor(float(int(self.awaken_step) >= 0))}

    def exploration_std(self, agent, step):
        cfg = self.cfg
        sigma = dormant_std(float(self.beta), cfg.dormant_temp, cfg.target_dormant_ratio)
        awake = int(self.awaken_step)
        return sigma if awake < 0 else max(sigma, agent.stddev(step - awake))

    def target_lambda(self):
        cfg = self.cfg
        if cfg.lambda_mode == "constant":
            return cfg.target_lambda
        return target_lambda(float(self.beta), cfg.target_lambda, cfg.lambda_temp, cfg.target_dormant_ratio)

    def target_value(self, agent, next_h, next_proprio, target_q):
        lam = self.target_lambda()
        return lam * self.value(next_h, next_proprio).float() + (1.0 - lam) * target_q

    def loss(self, agent, encoded, batch, step):
        with torch.no_grad():
            q1, q2 = agent.critic.heads(encoded.trunk.detach(), batch.action, batch.proprio)
            q = torch.min(q1, q2).float()
        value = self.value(encoded.h.detach(), batch.proprio).float()
        loss = expectile_loss(value, q, self.cfg.expectile)
        return loss, {"drm_value_loss": loss.detach(), "drm_value": value.detach().mean()}
