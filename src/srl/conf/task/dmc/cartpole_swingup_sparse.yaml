# @package _global_
# DeepMind Control cartpole_swingup_sparse, DrQ-v2's 'medium' preset.
defaults:
  - /preset/medium
task_name: dmc/cartpole_swingup_sparse
