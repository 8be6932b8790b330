"""Agents: the DrQ-v2 backbone plus the objectives a method adds. ``make_agent(cfg, ...)`` picks by name.

A method is an entry of ``REGISTRY``: a function ``(cfg, repr_dim, action_dim) -> [Objective, ...]``, and,
if it changes the backbone's learning rule, of ``MECHANISMS`` too.
"""

from srl.agents.dbc import DBCObjective
from srl.agents.drm import DrMMechanism
from srl.agents.drqv2 import DrQV2Agent
from srl.agents.kemertas import KemertasObjective
from srl.agents.objective import Encoded, Objective
from srl.agents.sac import SACAgent
from srl.agents.srl import SRLObjective
from srl.bisim.norm import max_norm
from srl.errors import UserError

REGISTRY = {
    "drqv2": lambda cfg, repr_dim, action_dim: [],
    "srl": lambda cfg, repr_dim, action_dim: [SRLObjective(cfg, repr_dim, action_dim)],
    "dbc": lambda cfg, repr_dim, action_dim: [DBCObjective(cfg, repr_dim, action_dim)],
    "drm": lambda cfg, repr_dim, action_dim: [],
    "kemertas": lambda cfg, repr_dim, action_dim: [KemertasObjective(cfg, repr_dim, action_dim)],
}
# Methods that change the backbone's learning rule: (cfg, repr_dim, proprio_dim) -> Mechanism.
MECHANISMS = {
    "drm": lambda cfg, repr_dim, proprio_dim: DrMMechanism(cfg, repr_dim, proprio_dim),
}


def make_agent(cfg, obs_shape, obs_dtype, action_dim, device, proprio_dim=None):
    """The agent of ``cfg.agent.name``; ``proprio_dim`` defaults to what ``cfg`` fuses (``srl.envs.proprio_dim``)."""
    name = cfg.agent.name
    if name not in REGISTRY:
        raise UserError(f"unknown agent {name!r}: choose one of {', '.join(sorted(REGISTRY))}")
    build = REGISTRY[name]
    if proprio_dim is None:
        from srl.envs import proprio_dim as configured

        proprio_dim = configured(cfg)
    if cfg.backbone.name == "sac":
        kem = cfg.kemertas
        radius = None
        if name == "kemertas" and kem.max_norm:  # their normed encoder: the ball is part of it
            radius = max_norm(kem.c_r, cfg.discount if kem.c_t is None else kem.c_t)
        return SACAgent(obs_shape, obs_dtype, action_dim, cfg, device,
                        objectives=lambda repr_dim: build(cfg, repr_dim, action_dim), max_norm=radius)
    mechanism = MECHANISMS.get(name)
    return DrQV2Agent(obs_shape, obs_dtype, action_dim, cfg, device,
                      objectives=lambda repr_dim: build(cfg, repr_dim, action_dim), proprio_dim=proprio_dim,
                      mechanism=None if mechanism is None else lambda repr_dim: mechanism(cfg, repr_dim, proprio_dim),
                      critic_head=cfg.drm.critic_head if name == "drm" else "mlp")


__all__ = ["DBCObjective", "DrMMechanism", "DrQV2Agent", "Encoded", "KemertasObjective", "MECHANISMS",
           "Objective", "REGISTRY", "SACAgent", "SRLObjective", "make_agent"]
