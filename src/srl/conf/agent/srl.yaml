# @package _global_
# SRL: DrQ-v2 plus the reward-free weak-bisimulation objective on the critic-trunk latent (Table 3 defaults).
# Every key and its alternatives: the SRLConfig docstring in srl/config.py; readings: spec 8.2-8.3.
agent:
  name: srl
srl:
  coef: 1.0
  T: 2
  mu_c: 0.5
  c1: 0.1  # Assumption A.1 only (mu_c >= 2 C_1); no loss reads it
  latent: trunk
  distance: l2
  target: unrolled
  eps_mode: joint
  model: deterministic
