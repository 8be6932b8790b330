# @package _global_
# DrM (Xu et al. 2024) as a mechanism of the DrQ-v2 backbone: the actor's dormant ratio steers the
# exploration std, blends an expectile value into the critic target and sets how hard the periodic
# perturbation resets the networks. Its keys (drm.*) are in config.yaml and typed in srl/config.py
# (DrMConfig, DMC defaults); the metaworld, adroit and humanoid task presets set DrM's values for those
# (their drm: sections); spec/algorithms.md 4 and 7.2.
agent:
  name: drm
