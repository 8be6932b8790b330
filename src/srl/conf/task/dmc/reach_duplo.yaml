# @package _global_
# DeepMind Control reach_duplo, DrQ-v2's 'medium' preset.
defaults:
  - /preset/medium
task_name: dmc/reach_duplo
