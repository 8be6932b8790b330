"""Kemertas & Aumentado-Armstrong's two additions, for any objective with a latent model (docs/methods/kemertas.md#extras).

In their code (RobustBisimulation train.py, agent/bisim_agent.py) both are flags of their own, independent of the
bisimulation loss (``--intrinsic_reward_type forward_mean``, ``--latent_prior inverse_dynamics``), so here they are
the keys ``extras.*``, read by every objective that has a latent model P (srl, dbc, kemertas; ``Method.takes_extras``):

    IR:  r <- r + w_IR 1/2 min( mean_d (mu(z(s_t), a_t) - z(s_{t+1}))_d^2, r_max )   added before storage, every step
    ID:  L <- L + w_ID mean_{b, k} | a_t - g([z(s_t), z(s_{t+1})]) |_k                 gradient to both z

z is the objective's own latent (Kemertas': on the ball), mu its latent model's mean, a the action on the
environment's scale (``sac.objective_action_scale``). IR clips the mean squared error and then halves it, as their
``compute_curiosity_reward`` does (``0.5 * mse.clamp(max=IR_max)``), so a step pays at most w_IR r_max / 2
(``extras.ir_order``; docs/decisions.md#d43). g is their Pathak-style inverse model, Linear(2d, 256) ELU Linear(256,
128) ELU Linear(128, |A|), stepped with its own Adam setting (lr 1e-4, weight decay 1e-5, their
``setup_inverse_dynamics_predictor``). The weights come from the task presets (their ``_defaults_w``).
"""

from dataclasses import dataclass
from typing import Optional

import torch

from srl.bisim.norm import IR_ORDERS, InverseDynamics, intrinsic_reward
from srl.errors import UserError
from srl.schema import key

INVERSE_ADAM = {"lr": 1e-4, "weight_decay": 1e-5}  # their invdyn_optimizer


@dataclass
class ExtrasConfig:
    """Kemertas et al.'s intrinsic reward and inverse dynamics for srl, dbc and kemertas."""

    ir: Optional[bool] = key(None, "their forward-model intrinsic reward; null: the method's default (on for "
                             "kemertas where the task preset sets a weight, off for srl and dbc)")
    id: Optional[bool] = key(None, "their inverse-dynamics regulariser; null: the method's default, as ir")
    ir_weight: float = key(0.0, "w_IR (the gym presets: 2.0 cartpole, 0.1 pendulum, their train.py)", least=0)
    ir_max: float = key(0.1, "r_max, the clip of the forward model's mean squared error", least=0)
    ir_order: str = key("clip_then_half", "clip_then_half, their 0.5 min(mse, r_max); half_then_clip, min(0.5 mse, "
                        "r_max), what srl did before (a bonus capped at twice theirs)", choices=IR_ORDERS)
    id_weight: float = key(0.0, "w_ID (the gym presets: 1.0 cartpole, 0.1 pendulum)", least=0)


def resolve(cfg, method):
    """Turn ``extras.ir`` and ``extras.id`` of null into the method's default, and refuse what cannot act."""
    extras = cfg.extras
    for switch, weight in (("ir", "ir_weight"), ("id", "id_weight")):
        if extras[switch] is None:
            extras[switch] = bool(method.extras_default and extras[weight] > 0)
        elif extras[switch] and not method.takes_extras:
            from srl.agents.registry import methods  # the registry imports this module's section

            taking = ", ".join(sorted(name for name, each in methods().items() if each.takes_extras))
            raise UserError(f"extras.{switch}=true is read by {taking} only, not agent={method.name}: use one of "
                            "them, or drop it")
        elif extras[switch] and extras[weight] <= 0:
            raise UserError(f"extras.{switch}=true with extras.{weight}=0 adds nothing: set extras.{weight} (the gym "
                            "presets set their per-task weight)")


class WithExtras:
    """The glue an objective with a latent model mixes in: it provides ``embed(encoded)``, its latent with gradient,
    ``embed_obs(agent, obs, augment)``, the latent of other observations, and ``predict(z, action)``."""

    def attach_extras(self, cfg, latent_dim, action_dim):
        extras = cfg.extras
        self.ir_weight = extras.ir_weight if extras.ir else 0.0
        self.ir_max, self.ir_order = extras.ir_max, extras.ir_order
        self.id_weight = extras.id_weight if extras.id else 0.0
        self.gives_reward_bonus = self.ir_weight > 0
        # Named ``inverse`` on the objective, as Kemertas' objective had it: their checkpoints load as they were.
        self.inverse = InverseDynamics(latent_dim, action_dim) if self.id_weight > 0 else None

    def param_groups(self, lr):
        if self.inverse is None:
            return super().param_groups(lr)
        inverse = set(self.inverse.parameters())
        rest = [p for p in self.parameters() if p.requires_grad and p not in inverse]
        return [{"params": rest}, {"params": list(self.inverse.parameters()), **INVERSE_ADAM}]

    def extras_loss(self, agent, encoded, batch):
        """(w_ID L_ID on the batch, its metrics), or (None, {}) without inverse dynamics."""
        if self.inverse is None:
            return None, {}
        z = self.embed(encoded)
        next_z = self.embed_obs(agent, batch.window_obs[:, 0])
        inverse_loss = self.inverse.loss(z, next_z, batch.action)
        return self.id_weight * inverse_loss, {"inverse_loss": inverse_loss.detach()}

    @torch.no_grad()
    def reward_bonus(self, agent, obs, action, next_obs):
        obs, next_obs = (torch.as_tensor(o, device=agent.device).unsqueeze(0) for o in (obs, next_obs))
        action = torch.as_tensor(action, dtype=torch.float32, device=agent.device).unsqueeze(0)
        z = self.embed_obs(agent, obs, augment=False)
        next_z = self.embed_obs(agent, next_obs, augment=False)
        mu, _ = self.predict(z, action)
        return self.ir_weight * float(intrinsic_reward(mu, next_z, self.ir_max, self.ir_order))
