# @package _global_
# DeepMind Control hopper_hop, DrQ-v2's 'medium' preset.
defaults:
  - /preset/medium
task_name: dmc/hopper_hop
