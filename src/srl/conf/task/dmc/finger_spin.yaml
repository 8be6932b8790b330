# @package _global_
# DeepMind Control finger_spin, DrQ-v2's 'easy' preset.
defaults:
  - /preset/easy
task_name: dmc/finger_spin
