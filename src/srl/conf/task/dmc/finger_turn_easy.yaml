# @package _global_
# DeepMind Control finger_turn_easy, DrQ-v2's 'medium' preset.
defaults:
  - /preset/medium
task_name: dmc/finger_turn_easy
