# @package _global_
# SAC as DBC and Kemertas et al. train it (srl/agents/backbones/sac.py; RobustBisimulation's gym configs): their learning rates,
# widths, EMA rate, one-step targets and one update per step, over whatever the task preset set.
backbone:
  name: sac
lr: 1e-3
hidden_dim: 256
critic_target_tau: 0.005
nstep: 1
update_every_steps: 1
stddev_schedule: null  # SAC's policy learns its own std: a schedule would act on nothing, and is refused
