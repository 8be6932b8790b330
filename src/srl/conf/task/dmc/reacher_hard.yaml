# @package _global_
# DeepMind Control reacher_hard, DrQ-v2's 'medium' preset.
defaults:
  - /preset/medium
task_name: dmc/reacher_hard
