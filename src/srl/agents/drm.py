"""DrM (Xu et al. 2024) as a mechanism of the DrQ-v2 backbone (spec/algorithms.md 4): the actor's dormant
ratio beta steers exploration, exploitation and periodic resets.

    beta        = pooled fraction of dormant units of the actor's Linear layers, on this update's batch
    sigma(beta) = c / (1 + exp(-kappa (beta - beta*)))          c = drm.dormant_std_scale (1, DrM at HEAD)
    sigma_t     = sigma(beta)                                   before awakening
                = max(sigma(beta), schedule(t - t_awake))       after (t_awake: first beta < beta*)
    L_V         = mean( |tau_e - 1[u > 0]| u^2 ),  u = V(sg h) - min_k Q_k(sg h, a_t)       (V's own Adam,
                                                                 stepped before the critic's, as in DrM)
    y           = R + Gamma ( lambda V(h') + (1 - lambda) min_k Qbar_k(h', a') ),  lambda = lambda(beta)
    every N steps: theta <- alpha theta + (1 - alpha) theta_fresh on the Linear layers of encoder, actor,
                   critic, target critic and V, alpha = clip(1 - 2 beta, 0.2, max); all Adam states cleared

beta is read from the forward pass of the actor that the actor update makes anyway (hooks, no extra pass);
that forward is moved before the critic step, which does not change it (the critic step leaves the actor
alone). Not reproduced from the published code (spec 4.4 and 4.5): the broken ``max`` std type, and the
online Q values left attached in L_V (they are detached here; the gradient they carried was thrown away).
MetaWorld's and Adroit's differences are configuration (their task presets' ``drm:`` sections).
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
        # Saved with the agent; their Python copies below spare a device sync per use.
        self.register_buffer("beta", torch.tensor(1.0))  # DrM starts fully dormant: sigma(1) is near its top
        self.register_buffer("awaken_step", torch.tensor(-1, dtype=torch.long))  # -1: not yet
        self._beta, self._awaken = 1.0, -1
        self.register_load_state_dict_post_hook(lambda module, _: module._sync_from_buffers())
        self.monitor = None

    def _sync_from_buffers(self):
        self._beta, self._awaken = float(self.beta), int(self.awaken_step)

    def attach(self, agent):
        self.monitor = DormantMonitor(agent.actor, self.cfg.dormant_threshold)

    def optimizers(self):
        return {"value_opt": self.optimizer}

    # --- the hooks ---
    def before_update(self, agent, step):
        if step == 0 or step % self.cfg.perturb_interval:
            return {}
        alpha = perturb_factor(self._beta, self.cfg.perturb_rate, self.cfg.min_perturb_factor,
                               self.cfg.max_perturb_factor)
        # Every interval, as DrM does, even at alpha = 1 (weights kept, Adam's moments cleared all the same).
        for module in (agent.encoder, agent.actor, agent.critic, agent.critic_target, self.value):
            perturb_linear_(module, alpha)  # the target critic draws a fresh init of its own
        for optimizer in agent.optimizers().values():  # the value's Adam among them
            optimizer.state.clear()
        return {"drm_perturb_factor": torch.tensor(alpha)}

    def actor_recording(self):
        return self.monitor.recording()

    def after_actor_forward(self, agent, step):
        beta = self.monitor.ratio()
        self._beta = beta
        self.beta.fill_(beta)
        cfg = self.cfg
        past_seed = step > self.seed_steps or not cfg.awaken_after_seed
        if self._awaken < 0 and beta < cfg.target_dormant_ratio and past_seed:
            self._awaken = step
            self.awaken_step.fill_(step)
        return {"actor_dormant_ratio": torch.tensor(beta), "drm_lambda": torch.tensor(self.target_lambda()),
                "drm_awakened": torch.tensor(float(self._awaken >= 0))}

    def exploration_std(self, agent, step):
        cfg = self.cfg
        sigma = cfg.dormant_std_scale * dormant_std(self._beta, cfg.dormant_temp, cfg.target_dormant_ratio)
        return sigma if self._awaken < 0 else max(sigma, agent.stddev(step - self._awaken))

    def target_lambda(self):
        cfg = self.cfg
        if cfg.lambda_mode == "constant":
            return cfg.target_lambda
        return target_lambda(self._beta, cfg.target_lambda, cfg.lambda_temp, cfg.target_dormant_ratio)

    def target_value(self, agent, next_h, next_proprio, target_q):
        lam = self.target_lambda()
        return lam * self.value(next_h, next_proprio).float() + (1.0 - lam) * target_q

    def update(self, agent, encoded, batch, step):
        """V's expectile step on this batch, against the critic before its own step (DrM's order)."""
        with torch.no_grad():
            q1, q2 = agent.critic.heads(encoded.trunk.detach(), batch.action, batch.proprio)
            q = torch.min(q1, q2).float()
        value = self.value(encoded.h.detach(), batch.proprio).float()
        loss = expectile_loss(value, q, self.cfg.expectile)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        return {"drm_value_loss": loss.detach(), "drm_value": value.detach().mean()}
