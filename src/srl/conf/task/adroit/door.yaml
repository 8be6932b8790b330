# @package _global_
# Adroit door: undo the latch and swing the door open; the door's position is random (AdroitHandDoor-v1).
defaults:
  - /preset/adroit
task_name: adroit/door
drm:
  expectile: 0.6  # DrM's door (drm_adroit.yaml)
