# @package _global_
# DeepMind Control acrobot_swingup, DrQ-v2's 'medium' preset.
defaults:
  - /preset/medium
task_name: dmc/acrobot_swingup
