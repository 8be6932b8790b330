# @package _global_
# DBC (Zhang et al. 2021) on the DrQ-v2 backbone: bisimulation with the reward difference, a probabilistic
# transition model and a reward decoder whose losses also train the encoder. Its keys (dbc.*) are in
# config.yaml and typed in srl/config.py (DBCConfig); readings: spec/algorithms.md 2.2 and ambiguity 27.
agent:
  name: dbc
