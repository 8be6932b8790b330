"""DrM (Xu et al. 2024) as a mechanism of the DrQ-v2 backbone (docs/methods/drm.md): the actor's dormant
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
alone). Not reproduced from the published code (docs/decisions.md#d35): the broken ``max`` std type, and the
online Q values left attached in L_V (they are detached here; the gradient they carried was thrown away).
MetaWorld's and Adroit's differences are configuration (their task presets' ``drm:`` sections).
"""

from dataclasses import dataclass

import torch

from srl.agents.mechanisms.dormant import (
    DormantMonitor, dormant_std, expectile_loss, perturb_factor, perturb_linear_, target_lambda,
)
from srl.agents.mechanisms.base import Mechanism
from srl.agents.registry import Method, register
from srl.errors import UserError
from srl.nets.actor_critic import ValueNet
from srl.schema import key


@dataclass
class DrMConfig:
    """DrM's keys, DMC defaults from its code at HEAD (agents/drm.py); the metaworld, adroit and humanoid task
    presets set DrM's values for those (their drm: sections)."""

    dormant_threshold: float = key(0.025, "a unit is dormant below this fraction of its layer's mean |output|",
                                   least=0, most=1)
    target_dormant_ratio: float = key(0.2, "beta*: the centre of the std and lambda sigmoids, the awakening bar",
                                      least=0, most=1)
    dormant_temp: float = key(10.0, "kappa of sigma(beta) = c / (1 + exp(-kappa (beta - beta*)))")
    dormant_std_scale: float = key(1.0, "c: 1 in DrM at HEAD (agents/drm.py, drm_mw.py, drm_adroit.py); its first "
                                   "commit had 0.8 on DMC", least=0, most=1)
    target_lambda: float = key(0.6, "lambda*: the most weight the expectile value gets in the critic target",
                               least=0, most=1)
    lambda_temp: float = key(50.0, "kappa_lambda of lambda(beta) = lambda* / (1 + exp(kappa_lambda (beta - beta*)))")
    lambda_mode: str = key("dormant", "dormant (DMC, Adroit: lambda(beta)) or constant (MetaWorld: lambda*)",
                           choices=("dormant", "constant"))
    expectile: float = key(0.9, "tau_e of the value's expectile regression (Adroit 0.7, door 0.6)", least=0, most=1)
    perturb_interval: int = key(100_000, "agent steps between perturbations", least=1)
    perturb_rate: float = key(2.0, "alpha = clip(1 - rate beta, min_perturb_factor, max_perturb_factor)")
    min_perturb_factor: float = key(0.2, "the least perturbation factor", least=0, most=1)
    max_perturb_factor: float = key(1.0, "the largest: per task in DrM, DMC 0.6-1.0, MetaWorld 0.95, Adroit 0.9",
                                    least=0, most=1)
    awaken_after_seed: bool = key(True, "awakening only after the seed phase (DMC, Adroit; DrM's MetaWorld omits it)")
    critic_head: str = key("mlp", "mlp (DrQ-v2's) or dropout_layernorm (DrM's MetaWorld Q heads)",
                           choices=("mlp", "dropout_layernorm"))


def check(cfg):
    if cfg.drm.min_perturb_factor > cfg.drm.max_perturb_factor:
        raise UserError(f"drm.min_perturb_factor={cfg.drm.min_perturb_factor} exceeds drm.max_perturb_factor="
                        f"{cfg.drm.max_perturb_factor}: lower the first or raise the second")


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

    def observe(self, agent, encoded, batch, step):
        """The actor update's forward, made before the critic step (which leaves the actor alone) and recorded to
        read the dormant ratio; then V's expectile step. The std is not needed for the mean."""
        with self.monitor.recording():
            actor_mean = agent.actor(encoded.h.detach(), 1.0, batch.proprio).mean
        metrics = self.read_dormant_ratio(step)
        metrics.update(self.value_step(agent, encoded, batch))
        return actor_mean, metrics

    def read_dormant_ratio(self, step):
        """beta of the forward just recorded; the awakening step, the first past the seed phase with beta < beta*."""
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

    def value_step(self, agent, encoded, batch):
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


register(Method(name="drm", section=DrMConfig, diagnostic="drm_value_loss", check=check,
                summary="the actor's dormant ratio steers exploration, an expectile value target and periodic "
                        "perturbations (Xu et al. 2024)",
                mechanism=lambda cfg, repr_dim, proprio_dim: DrMMechanism(cfg, repr_dim, proprio_dim),
                backbones=("drqv2",), compiles=False,
                backbone_options=lambda cfg: {"critic_head": cfg.drm.critic_head}))
