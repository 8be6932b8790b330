# @package _global_
# DeepMind Control walker_stand, DrQ-v2's 'easy' preset.
defaults:
  - /preset/easy
task_name: dmc/walker_stand
