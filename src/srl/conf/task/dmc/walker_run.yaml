# @package _global_
# DeepMind Control walker_run, DrQ-v2's 'medium' preset.
task_name: dmc/walker_run
num_train_frames: 3100000
stddev_schedule: 'linear(1.0,0.1,500000)'
batch_size: 512  # Table 3; DrQ-v2 also sets nstep 1 here, Table 3 keeps nstep 3
