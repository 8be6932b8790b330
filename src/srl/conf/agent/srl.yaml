# @package _global_
# SRL: DrQ-v2 plus the reward-free weak-bisimulation objective on the critic-trunk latent. Its keys (srl.*,
# Table 3 defaults: T=2, mu_c=0.5, C_1=0.1) are in config.yaml and typed, with their alternatives, in
# srl/config.py (SRLConfig); the readings behind them: spec/algorithms.md 8.2-8.3.
agent:
  name: srl
