# @package _global_
# Adroit hammer: pick up a hammer and drive a nail into a board of random height (AdroitHandHammer-v1).
defaults:
  - /preset/adroit
task_name: adroit/hammer
