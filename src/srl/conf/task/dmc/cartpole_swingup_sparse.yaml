# @package _global_
# DeepMind Control cartpole_swingup_sparse, DrQ-v2's 'medium' preset.
task_name: dmc/cartpole_swingup_sparse
num_train_frames: 3100000
stddev_schedule: 'linear(1.0,0.1,500000)'
