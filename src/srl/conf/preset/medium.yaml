# @package _global_
# DrQ-v2's 'medium' preset (cfgs/task/medium.yaml): 3.1M frames, the std decaying over 500k steps. DMC tasks
# that DrQ-v2 does not list get it too.
num_train_frames: 3100000
stddev_schedule: 'linear(1.0,0.1,500000)'
