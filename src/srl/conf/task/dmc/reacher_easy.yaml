# @package _global_
# DeepMind Control reacher_easy, DrQ-v2's 'medium' preset.
task_name: dmc/reacher_easy
num_train_frames: 3100000
stddev_schedule: 'linear(1.0,0.1,500000)'
