# @package _global_
# DeepMind Control cheetah_run, DrQ-v2's 'medium' preset.
defaults:
  - /preset/medium
task_name: dmc/cheetah_run
