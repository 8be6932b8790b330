# @package _global_
# DeepMind Control cup_catch, DrQ-v2's 'easy' preset.
defaults:
  - /preset/easy
task_name: dmc/cup_catch
