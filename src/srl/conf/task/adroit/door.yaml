# @package _global_
# Adroit door: undo the latch and swing the door open; the door's position is random (AdroitHandDoor-v1).
# DrM's Adroit setup (spec/algorithms.md 6.3 and 7.2: drm_adroit.yaml, adroit_medium); the env is srl.envs.adroit.
# Camera: vil_camera; DrM's 'top' is not in the 1.4.2 XML. Episodes: the registered 200 frames, as mj_envs.
task_name: adroit/door
frame_stack: 1  # DrM: one frame, fused with the 24-d hand state (ambiguity 20)
proprio: true  # DrM's fusion of the hand state into actor and critic; proprio=false for pixels only
action_repeat: 2  # DrM
discount: 0.99  # DrM (with nstep 3, the default)
num_train_frames: 4000000  # ambiguity 17: DrM's 6.1M, capped at SRL's "1 ~ 4M"
stddev_schedule: 'linear(1.0,0.1,500000)'  # DrM
drm:  # DrM's Adroit agent (drm_adroit.yaml, spec 7.2); read by agent=drm only
  expectile: 0.6
  max_perturb_factor: 0.9
