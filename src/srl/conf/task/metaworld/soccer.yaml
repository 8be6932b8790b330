# @package _global_
# Meta-World v3 soccer, a task of Table 4: the suite's preset, which is DrM's MetaWorld setup.
# DrM's soccer.yaml inherits the DMC 'medium' preset by mistake; the values are its MetaWorld ones.
defaults:
  - /preset/metaworld
task_name: metaworld/soccer
