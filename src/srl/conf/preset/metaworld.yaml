# @package _global_
# Every Meta-World v3 task: 500 frames per episode, the dense v2 reward, camera corner2, fresh object and goal
# positions on every reset (srl/envs/metaworld.py), with DrM's MetaWorld settings (cfgs/task/metaworld.yaml).
defaults:
  - medium  # DrQ-v2's 'medium' exploration, also DrM's MetaWorld one
discount: 0.97  # Table 3's gamma for MetaWorld, also DrM's effective one
frame_stack: 3  # DrM hard-codes 3
action_repeat: 2  # DrM: 250 agent steps per 500-frame episode
num_train_frames: 2100000  # DrM's MetaWorld preset, within the paper's 1-4M
# nstep keeps the default 3 (Table 3); nstep=10 reproduces DrM's effective setting.
drm:  # DrM's MetaWorld agent (drm_mw.yaml); read by agent=drm only
  lambda_mode: constant
  target_lambda: 0.5
  max_perturb_factor: 0.95
  awaken_after_seed: false
  critic_head: dropout_layernorm
