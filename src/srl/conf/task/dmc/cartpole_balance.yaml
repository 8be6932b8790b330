# @package _global_
# DeepMind Control cartpole_balance, DrQ-v2's 'easy' preset.
task_name: dmc/cartpole_balance
num_train_frames: 1100000
stddev_schedule: 'linear(1.0,0.1,100000)'
