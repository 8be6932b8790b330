# @package _global_
# Adroit relocate: carry a ball to a random target position (AdroitHandRelocate-v1).
defaults:
  - /preset/adroit
task_name: adroit/relocate
