# @package _global_
# DeepMind Control walker_walk, DrQ-v2's 'easy' preset.
defaults:
  - /preset/easy
task_name: dmc/walker_walk
batch_size: 512  # Table 3; DrQ-v2 also sets nstep 1 here, Table 3 keeps nstep 3
