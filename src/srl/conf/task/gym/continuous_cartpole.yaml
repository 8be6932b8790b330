# @package _global_
# Kemertas & Aumentado-Armstrong (2021)'s ContinuousCartpole-v0 with a sparse reward (spec/algorithms.md 6.4):
# reward 1 only within 1% of the failure limits (|x| <= 0.024, |theta| <= 0.12 deg), on 4-d states.
task_name: gym/continuous_cartpole
obs: states  # the gym suite has no pixels
frame_stack: 1  # the state is Markov; [KEM] stacks nothing
action_repeat: 1  # spec 5.5
sparsity: 0.01  # [KEM] scripts; the eval env stays dense unless eval_sparse=true (spec 6.4, ambiguity 23)
num_train_frames: 50000  # spec 6.4: 50k env steps (frames = steps at action_repeat 1)
num_seed_frames: 1000  # spec 5.5: init_steps = 1000
eval_every_frames: 2000  # spec 6.4: every 10 episodes of at most 200 steps
num_eval_episodes: 20  # spec 6.4 (cartpole, [KEM] defaults)
batch_size: 512  # spec 5.5 / 6.4
replay_buffer_size: 50000  # spec 5.5 / 6.4: holds the whole run
# Not in [KEM], which trains SAC: DrQ-v2's noise decays over 20% of the run, near its 'medium' preset's 16%.
stddev_schedule: 'linear(1.0,0.1,10000)'
kemertas:  # their configuration for this task (spec 5.3-5.5, ambiguity 24: normed + IR + ID); agent=kemertas only
  max_norm: true  # kemertas.max_norm=false: their "without norm" variant of Fig. 12
  ir_weight: 2.0
  ir_max: 0.1
  id_weight: 1.0
