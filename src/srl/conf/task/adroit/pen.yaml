# @package _global_
# Adroit pen: reorient a pen in hand to a random target orientation (AdroitHandPen-v1).
defaults:
  - /preset/adroit
task_name: adroit/pen
