# @package _global_
# DrQ-v2's 'hard' preset (cfgs/task/hard.yaml): 30.1M frames, the std decaying over 2M steps.
num_train_frames: 30100000
stddev_schedule: 'linear(1.0,0.1,2000000)'
