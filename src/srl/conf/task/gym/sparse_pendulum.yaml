# @package _global_
# Kemertas & Aumentado-Armstrong (2021)'s SparsePendulum-v0 (docs/suites.md): reward 1 only while the
# pole is within 0.1 deg of upright, on 3-d states [cos theta, sin theta, theta_dot].
task_name: gym/sparse_pendulum
obs: states  # the gym suite has no pixels
frame_stack: 1  # the state is Markov; their code stacks nothing
action_repeat: 1  # their train.py
sparsity: 0.1  # their scripts (tol = 1 deg x 0.1); the eval env uses tol = 1 deg unless eval_sparse=true (docs/decisions.md#d24)
num_train_frames: 100000  # their scripts: 100k env steps (frames = steps at action_repeat 1)
num_seed_frames: 1000  # their train.py: init_steps = 1000
eval_every_frames: 1000  # their scripts: every 5 episodes of 200 steps
num_eval_episodes: 10  # their pendulum scripts
batch_size: 512  # their train.py and scripts
replay_buffer_size: 50000  # their train.py and scripts
# For the DrQ-v2 backbone only (backbone=sac nulls it: SAC's policy learns its own std; docs/decisions.md#d46):
# DrQ-v2's noise decays over 20% of the run, near its 'medium' preset's 16%.
stddev_schedule: 'linear(1.0,0.1,20000)'
kemertas:  # their configuration for this task (their scripts; docs/decisions.md#d25: normed + IR + ID); agent=kemertas only
  max_norm: true  # kemertas.max_norm=false: their "without norm" variant of Fig. 12
extras:  # their per-task weights (train.py, _defaults_w): on for agent=kemertas, and for srl or dbc with extras.ir/id=true
  ir_weight: 0.1
  ir_max: 0.1
  id_weight: 0.1
sac:  # read by backbone=sac only
  action_scale: 2.0  # log pi of the torque in [-2, 2], as their pendulum computes it (srl/agents/backbones/sac.py)
