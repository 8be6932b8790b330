# @package _global_
# DeepMind Control walker_run, DrQ-v2's 'medium' preset.
defaults:
  - /preset/medium
task_name: dmc/walker_run
batch_size: 512  # Table 3; DrQ-v2 also sets nstep 1 here, Table 3 keeps nstep 3
