# @package _global_
# DeepMind Control hopper_stand, DrQ-v2's 'easy' preset.
task_name: dmc/hopper_stand
num_train_frames: 1100000
stddev_schedule: 'linear(1.0,0.1,100000)'
