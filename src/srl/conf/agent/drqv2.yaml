# @package _global_
# DrQ-v2 (Yarats et al. 2021): the backbone alone, no representation objective.
agent:
  name: drqv2
