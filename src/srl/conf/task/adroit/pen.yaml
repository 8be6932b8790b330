# @package _global_
# Adroit pen: reorient a pen in hand to a random target orientation (AdroitHandPen-v1).
# DrM's Adroit setup (spec/algorithms.md 6.3 and 7.2: drm_adroit.yaml, adroit_medium); the env is srl.envs.adroit.
# Episodes: the 200 frames gymnasium-robotics 1.4.2 registers; DrM's mj_envs pen-v0 had 100 (max_episode_frames=100).
task_name: adroit/pen
frame_stack: 1  # DrM: one frame, fused with the 24-d hand state (ambiguity 20)
proprio: true  # DrM's fusion of the hand state into actor and critic; proprio=false for pixels only
action_repeat: 2  # DrM
discount: 0.99  # DrM (with nstep 3, the default)
num_train_frames: 4000000  # ambiguity 17: DrM's 6.1M, capped at SRL's "1 ~ 4M"
stddev_schedule: 'linear(1.0,0.1,500000)'  # DrM
drm:  # DrM's Adroit agent (drm_adroit.yaml, spec 7.2); read by agent=drm only
  expectile: 0.7
  max_perturb_factor: 0.9
