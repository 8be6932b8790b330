# @package _global_
# DBC (Zhang et al. 2021) on the DrQ-v2 backbone: bisimulation with the reward difference, a probabilistic
# transition model and a reward decoder, whose losses also train the encoder (spec 2.2, ambiguity 27).
agent:
  name: dbc
dbc:
  coef: 0.5
  latent: trunk
  distance: huber_elementwise
  model: probabilistic
