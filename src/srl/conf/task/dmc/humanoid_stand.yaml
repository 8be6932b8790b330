# @package _global_
# DeepMind Control humanoid_stand, DrQ-v2's 'hard' preset.
task_name: dmc/humanoid_stand
num_train_frames: 30100000
stddev_schedule: 'linear(1.0,0.1,2000000)'
lr: 8e-5
feature_dim: 100
