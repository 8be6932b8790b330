# @package _global_
# SRL as Kemertas et al.'s update would step it, inserted into their agent (RobustBisimulation agent/bisim_agent.py,
# ``update``; docs/decisions.md#d44). Use with backbone=sac, their framework; extras.ir/id=true add their IR and ID.
agent:
  name: srl
srl:
  encoder_step: after  # their encoder_optimizer steps the bisimulation loss after the critic's own step
  coef: 0.5  # their bisim_coef
  T: 1  # their replay stores no future actions: the one-step target, from a_t alone
