# @package _global_
# Meta-World v3 box-close (MT1: one of 50 object/goal configurations per episode), 500 frames per episode,
# dense v2 reward, camera corner2 (spec/algorithms.md 6.2; srl/envs/metaworld.py).
# [DRM] has no config for this task; the values are its MetaWorld ones (cfgs/task/metaworld.yaml).
task_name: metaworld/box-close
discount: 0.97  # Table 3's gamma for MetaWorld, also DrM's effective one (spec 6.2, ambiguity 18)
frame_stack: 3  # DrM hard-codes 3 (spec 6.2)
action_repeat: 2  # DrM: 250 agent steps per 500-frame episode (spec 6.2)
num_train_frames: 2100000  # DrM's MetaWorld preset, within the paper's 1-4M (ambiguity 17)
stddev_schedule: 'linear(1.0,0.1,500000)'  # DrQ-v2's 'medium' preset, also DrM's MetaWorld one (spec 6.2, ambiguity 16)
# nstep keeps the default 3 (Table 3, ambiguity 18); nstep=10 reproduces DrM's effective setting.
drm:  # DrM's MetaWorld agent (drm_mw.yaml, spec 4.6 and 7.2); read by agent=drm only
  lambda_mode: constant
  target_lambda: 0.5
  max_perturb_factor: 0.95
  awaken_after_seed: false
  critic_head: dropout_layernorm
