# @package _global_
# DeepMind Control pendulum_swingup, DrQ-v2's 'easy' preset.
defaults:
  - /preset/easy
task_name: dmc/pendulum_swingup
