# @package _global_
# DeepMind Control humanoid_walk, DrQ-v2's 'hard' preset.
task_name: dmc/humanoid_walk
num_train_frames: 30100000
stddev_schedule: 'linear(1.0,0.1,2000000)'
lr: 8e-5
feature_dim: 100
drm:  # DrM's per-task perturbation bound (spec 7.2); read by agent=drm only
  max_perturb_factor: 0.9
