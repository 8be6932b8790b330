# @package _global_
# DeepMind Control humanoid_walk, DrQ-v2's 'hard' preset.
defaults:
  - /preset/hard
task_name: dmc/humanoid_walk
lr: 8e-5
feature_dim: 100
drm:  # DrM's per-task perturbation bound (DrM's cfgs); read by agent=drm only
  max_perturb_factor: 0.9
