# @package _global_
# DeepMind Control reacher_easy, DrQ-v2's 'medium' preset.
defaults:
  - /preset/medium
task_name: dmc/reacher_easy
