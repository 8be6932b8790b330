# @package _global_
# Kemertas & Aumentado-Armstrong (2021)'s ContinuousCartpole-v0 with a sparse reward (docs/suites.md):
# reward 1 only within 1% of the failure limits (|x| <= 0.024, |theta| <= 0.12 deg), on 4-d states.
task_name: gym/continuous_cartpole
obs: states  # the gym suite has no pixels
frame_stack: 1  # the state is Markov; their code stacks nothing
action_repeat: 1  # their train.py
sparsity: 0.01  # their scripts; the eval env stays dense unless eval_sparse=true (docs/decisions.md#d24)
num_train_frames: 50000  # their scripts: 50k env steps (frames = steps at action_repeat 1)
num_seed_frames: 1000  # their train.py: init_steps = 1000
eval_every_frames: 2000  # their scripts: every 10 episodes of at most 200 steps
num_eval_episodes: 20  # their cartpole defaults
batch_size: 512  # their train.py and scripts
replay_buffer_size: 50000  # their train.py and scripts: holds the whole run
# For the DrQ-v2 backbone only (backbone=sac nulls it: SAC's policy learns its own std; docs/decisions.md#d46):
# DrQ-v2's noise decays over 20% of the run, near its 'medium' preset's 16%.
stddev_schedule: 'linear(1.0,0.1,10000)'
kemertas:  # their configuration for this task (their scripts; docs/decisions.md#d25: normed + IR + ID); agent=kemertas only
  max_norm: true  # kemertas.max_norm=false: their "without norm" variant of Fig. 12
extras:  # their per-task weights (train.py, _defaults_w): on for agent=kemertas, and for srl or dbc with extras.ir/id=true
  ir_weight: 2.0
  ir_max: 0.1
  id_weight: 1.0
