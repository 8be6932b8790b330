"""Agents: the DrQ-v2 backbone plus the objectives a method adds. ``make_agent(cfg, ...)`` picks by name."""

from srl.agents.drqv2 import DrQV2Agent
from srl.agents.objective import Objective
from srl.errors import UserError


def _drqv2_objectives(cfg, obs_shape, action_dim):
    return []


# agent name -> builder of its objectives. A new method registers its objectives here.
REGISTRY = {"drqv2": _drqv2_objectives}


def make_agent(cfg, obs_shape, obs_dtype, action_dim, device):
    name = cfg.agent.name
    if name not in REGISTRY:
        raise UserError(f"unknown agent {name!r}: choose one of {', '.join(sorted(REGISTRY))}")
    objectives = REGISTRY[name](cfg, obs_shape, action_dim)
    return DrQV2Agent(obs_shape, obs_dtype, action_dim, cfg, device, objectives=objectives)


__all__ = ["DrQV2Agent", "Objective", "REGISTRY", "make_agent"]
