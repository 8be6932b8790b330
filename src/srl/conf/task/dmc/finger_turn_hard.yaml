# @package _global_
# DeepMind Control finger_turn_hard, DrQ-v2's 'medium' preset.
task_name: dmc/finger_turn_hard
num_train_frames: 3100000
stddev_schedule: 'linear(1.0,0.1,500000)'
