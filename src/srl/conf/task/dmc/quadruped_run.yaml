# @package _global_
# DeepMind Control quadruped_run, DrQ-v2's 'medium' preset.
defaults:
  - /preset/medium
task_name: dmc/quadruped_run
