# @package _global_
# DrQ-v2's 'easy' preset (cfgs/task/easy.yaml): 1.1M frames, the exploration std decaying over 100k steps.
num_train_frames: 1100000
stddev_schedule: 'linear(1.0,0.1,100000)'
