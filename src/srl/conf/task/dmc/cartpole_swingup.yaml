# @package _global_
# DeepMind Control cartpole_swingup, DrQ-v2's 'easy' preset.
defaults:
  - /preset/easy
task_name: dmc/cartpole_swingup
