# @package _global_
# DrM (Xu et al. 2024) as a mechanism of the DrQ-v2 backbone: the actor's dormant ratio steers the
# exploration std, blends an expectile value into the critic target and sets how hard the periodic
# perturbation resets the networks. Its keys (drm.*) are in config.yaml and typed in srl/config.py
# (DrMConfig, DMC defaults); spec/algorithms.md 4 and 7.2. Groundwork: the MetaWorld and Adroit variants
# and the per-task presets are still to come.
agent:
  name: drm
