# @package _global_
# DeepMind Control walker_walk, DrQ-v2's 'easy' preset.
task_name: dmc/walker_walk
num_train_frames: 1100000
stddev_schedule: 'linear(1.0,0.1,100000)'
batch_size: 512  # Table 3; DrQ-v2 also sets nstep 1 here, Table 3 keeps nstep 3
