# @package _global_
# Every Adroit task, DrM's setup (drm_adroit.yaml, adroit_medium); camera vil_camera (DrM's 'top' is not in
# gymnasium-robotics 1.4.2's XML); episodes of the registered length, as mj_envs.
frame_stack: 1  # DrM: one frame, fused with the 24-d hand state
proprio: true  # DrM's fusion of the hand state into actor and critic; proprio=false for pixels only
action_repeat: 2  # DrM
discount: 0.99  # DrM (with nstep 3, the default)
num_train_frames: 4000000  # DrM's 6.1M, capped at SRL's "1 ~ 4M"
stddev_schedule: 'linear(1.0,0.1,500000)'  # DrM
drm:  # DrM's Adroit agent (drm_adroit.yaml); read by agent=drm only
  expectile: 0.7
  max_perturb_factor: 0.9
