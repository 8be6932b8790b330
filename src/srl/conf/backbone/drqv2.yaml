# @package _global_
# DrQ-v2's actor-critic (Yarats et al. 2021): the default backbone, with Table 3's settings in config.yaml.
backbone:
  name: drqv2
