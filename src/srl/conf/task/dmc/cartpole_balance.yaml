# @package _global_
# DeepMind Control cartpole_balance, DrQ-v2's 'easy' preset.
defaults:
  - /preset/easy
task_name: dmc/cartpole_balance
