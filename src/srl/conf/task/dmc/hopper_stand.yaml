# @package _global_
# DeepMind Control hopper_stand, DrQ-v2's 'easy' preset.
defaults:
  - /preset/easy
task_name: dmc/hopper_stand
